"""The game side of the tile-matching game: sessions, Proof of Play, atlas, leaderboard.

``services``   session creation and move submission (incremental replay, refusals, match
               recording through ``tilegame.services.match_record``), XP and stats.
``selectors``  the caller's sessions, the verified state for resync, leaderboard, profile.
``atlas``      tiles cropped to their bounding box and compiled into one cached PNG.
``api`` / ``serializers`` / ``api_urls``  ``/api/v1/game/...`` (session users only).
``views``      the /play/ and /leaderboard/ pages and the profile section.
``conf``       every tunable number, read from settings with a default.
"""
