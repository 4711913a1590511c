// Sign in: email and password; a clear message for a wrong password, too many attempts,
// or a sign-in that expired. Someone with the same email and password in several clinics is
// asked which clinic (the server lists them): only then is the clinic shown.

import * as api from "../api.js";
import { h, heading } from "../dom.js";
import { describe } from "../errors.js";
import { ErrorCode } from "../constants.js";
import { field, formError, input, select, showFormError, clearErrors } from "../forms.js";

export function render(view, _params, app) {
  const email = input({ type: "email", autocomplete: "username", spellcheck: "false" });
  const password = input({ type: "password", autocomplete: "current-password" });
  const clinic = select([], "");
  const clinicField = field({
    name: "clinic_id",
    label: "Clinic",
    control: clinic,
    hint: "You have an account in each of these clinics: choose the one to work in now.",
  });
  clinicField.hidden = true;
  email.addEventListener("input", () => {
    clinicField.hidden = true; // another email: its clinics are not known
  });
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
    clinicField,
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
      const clinicId = clinicField.hidden ? null : clinic.value;
      await api.signIn(email.value.trim(), password.value, clinicId);
      await app.signedIn();
    } catch (error) {
      showFormError(form, describe(error));
      if (error.code === ErrorCode.clinic_needed) {
        const options = error.body.clinics.map(({ id, name }) => h("option", { value: id }, name));
        clinic.replaceChildren(...options); // the first is chosen until the clinician chooses
        clinicField.hidden = false;
        clinic.focus();
      } else {
        password.value = "";
        password.focus();
      }
      submit.disabled = false;
      submit.textContent = "Sign in";
    }
  });
  view.append(form);
  email.focus();
}
