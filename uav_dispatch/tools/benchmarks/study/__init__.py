"""The timing study of the paper's scenarios 2-4 (run by :mod:`.timing`).

``scenarios`` defines the paper's grids, ``engines`` what each engine's seconds include,
``run`` the measurement loop with time budgets and extrapolation, ``fit`` the regressions,
``report`` the CSV, JSON and PNG of a scenario and ``summary`` the Markdown summary.
"""
