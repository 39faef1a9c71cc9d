from django.apps import AppConfig


class AccountsConfig(AppConfig):
    name = "crowdplatform.accounts"
    label = "accounts"
    verbose_name = "Accounts and robot clients"

    def ready(self) -> None:
        from crowdplatform.accounts import signals  # noqa: F401

    def profile_section(self, user):
        """The worker's own skill record (only ever shown to themselves)."""
        from crowdplatform.accounts.selectors import skill_section

        return skill_section(user)
