// Sign in: email and password; a clear message for a wrong password, too many attempts,
// or a sign-in that expired.

import * as api from "../api.js";
import { h, heading } from "../dom.js";
import { describe } from "../errors.js";
import { field, formError, input, showFormError, clearErrors } from "../forms.js";

export function render(view, _params, app) {
  const email = input({ type: "email", autocomplete: "username", spellcheck: "false" });
  const password = input({ type: "password", autocomplete: "current-password" });
  const notice = app.takeNotice();
  const submit = h("button", { type: "submit", class: "button primary big" }, "Sign in");
  const form = h(
    "form",
    { class: "panel signin", novalidate: true },
    heading("Sign in to SynergyFit"),
    notice ? h("p", { class: "notice", role: "status" }, notice) : null,
    formError(),
    field({ name: "username", label: "Email", control: email, required: true }),
    field({ name: "password", label: "Password", control: password, required: true }),
    h("div", { class: "actions" }, submit),
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    if (!email.value.trim() || !password.value) {
      showFormError(form, "Enter your email and your password.");
      (email.value.trim() ? password : email).focus();
      return;
    }
    submit.disabled = true;
    submit.textContent = "Signing in…";
    try {
      await api.signIn(email.value.trim(), password.value);
      await app.signedIn();
    } catch (error) {
      showFormError(form, describe(error));
      password.value = "";
      password.focus();
      submit.disabled = false;
      submit.textContent = "Sign in";
    }
  });
  view.append(form);
  email.focus();
}
