"""Robot jobs: work the platform dispatches to a robot client (by webhook and a pollable
queue with leases). See :mod:`robots.jobs.services`."""
