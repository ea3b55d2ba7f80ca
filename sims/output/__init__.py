"""What a flight leaves behind: Rerun recordings (``recording``, written by a second process: ``writer``)
and offscreen-rendered frames and video (``render``)."""
