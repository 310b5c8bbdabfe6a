default: !!python/name:os.system
