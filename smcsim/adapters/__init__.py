"""smcsim's laws in other people's loops: ``dm_env`` environments of the scenarios
(``envs``) and ``make_policy`` for any MuJoCo cart-pole (``policy``).

The modules are imported by name (``smcsim.adapters.envs``); this package imports nothing.
"""
