from django.apps import AppConfig


class AccountsConfig(AppConfig):
    name = "crowdplatform.accounts"
    label = "accounts"
    verbose_name = "Accounts and robot clients"

    def ready(self) -> None:
        from crowdplatform.accounts import signals  # noqa: F401
