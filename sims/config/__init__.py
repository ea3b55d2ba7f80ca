"""One flight as one typed tree, and everything derived from it.

* ``sims.config.options``: the declaration language (``option``, ``Choice``, ``ConfigError``, ``flatten`` /
  ``unflatten``, CLI flags); every layer that declares options uses it, so it imports nothing of ours.
* ``sims.config.limits``: ``DivergenceLimits``, where a flight is stopped.
* ``sims.config.tree``: ``FlightConfig`` and its branches (trajectory, controller, disturbance, plant, ...).
* ``sims.config.files``: scenario and TOML file readers.
* ``sims.config.docs``: docs/configuration.md, generated from the tree.

Nothing is imported here: ``sims.config.options`` is read by layers below the tree.
"""
