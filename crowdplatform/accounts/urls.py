from django.contrib.auth import views as auth_views
from django.urls import path

from crowdplatform.accounts import views
from crowdplatform.accounts.forms import ThrottledLoginForm

urlpatterns = [
    path("signup/", views.signup, name="signup"),
    path(
        "login/", auth_views.LoginView.as_view(authentication_form=ThrottledLoginForm), name="login"
    ),
    path("logout/", auth_views.LogoutView.as_view(), name="logout"),
    path("profile/", views.profile, name="profile"),
]
