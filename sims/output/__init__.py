"""What a flight leaves behind: Rerun recordings (``recording``, written by a second process: ``writer``),
offscreen-rendered frames and video (``render``); and the documentation's figures (``figures``)."""
