"""Platform-wide Celery tasks."""

from celery import shared_task


@shared_task(
    name="crowdplatform.ping",
    ignore_result=False,
    acks_late=True,
    time_limit=30,
    soft_time_limit=20,
)
def ping(payload: str = "pong") -> str:
    """Answer with the payload: proves a worker is consuming the broker."""
    return payload
