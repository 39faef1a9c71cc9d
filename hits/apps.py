from django.apps import AppConfig


class HitsConfig(AppConfig):
    """Campaigns, HITs, assignments, qualifications and gold; worker pages; admin."""

    name = "hits"
    verbose_name = "HITs and campaigns"
    nav_links = [
        ("HITs", "hits:list", "Short paid tasks: build block models, rate them."),
        ("My work", "hits:my-work", "Your assignments, their status and your earnings."),
    ]

    def ready(self) -> None:
        # Register the kinds shipped with the platform before anything else registers one
        # (the registry loads the built-in modules only while it is empty).
        from .kinds import kind_choices

        kind_choices()
        # the sweep jobs.dispatch_fired recovers a lost enqueue of an on_finish_job
        from crowdplatform.core.jobspec import register_trigger_source

        from .events import finished_triggers

        register_trigger_source("hits.finished", finished_triggers)

    def profile_section(self, user):
        """The worker's record on the profile page: approval rate, approved HITs, earnings."""
        from .qualifications import format_number, worker_record
        from .selectors import earnings_of

        record = worker_record(worker=user)
        earnings = earnings_of(worker=user)
        return {
            "title": "Work record",
            "template": "hits/profile_section.html",
            "context": {
                "approval_rate": format_number(record.approval_rate),
                "approved": record.approved,
                "rejected": record.rejected,
                "submitted": record.submitted,
                "reviewed": record.reviewed,
                "earnings": earnings,
            },
        }
