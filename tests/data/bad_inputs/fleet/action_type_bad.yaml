env_id: uav_dispatch/Fleet-v0
kwargs:
  action_type: joystick
