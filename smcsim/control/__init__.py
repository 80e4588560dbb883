"""The control laws: the sliding-mode and PID controllers, their reaching laws and
saturations, and the cart-pole swing-up. A law sees a nominal model
(:class:`smcsim.plants.base.NominalModel`), never a plant.

The wing's modules are imported by name (``smcsim.control.controllers``); this package
imports nothing, so that a module below the simulation core can use one law alone.
"""
