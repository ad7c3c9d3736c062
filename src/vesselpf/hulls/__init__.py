"""Third-party hulls: the port map (``mapping``), its plan against their FMU (``plan``), the system with their hull
in place of our plant (``swap``), the hull alone through the map (``driver``), the trial and the open-loop probe of
``swap-hull`` (``trial``, ``probe``), and ``vesselpf identify`` (``manoeuvres``, ``identify``)."""
