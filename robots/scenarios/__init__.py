"""PURE of Django: the seeds' scenarios end to end, a robot and a simulated crowd talking to
the platform over HTTP only (``robots.client`` and ``robots.sim.crowd_http``).

One module per scenario (``robots/scenarios/<name>.py``), each with ``NAME``,
``DESCRIPTION`` and ``run(ctx: ScenarioContext) -> dict``; :func:`robots.scenarios.base.registry`
finds them. ``python manage.py run_scenario NAME`` prepares the platform (demo data, a robot
client, a user), points a context at a running or in-process server and writes the report.
"""
