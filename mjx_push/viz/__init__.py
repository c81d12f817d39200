"""Seeing trials: recorded trials read back (:mod:`.record`), MuJoCo renders of them (:mod:`.render`), videos
(:mod:`.video`, ``mjx-push video``), the scenario viewer (:mod:`.view`, ``mjx-push view``), the static HTML
report (:mod:`.html`) and the headless GL choice (:mod:`.gl`)."""
