// The clinicians screen (admins only): everyone with an account, a form to add one, and per
// clinician: deactivate or reactivate, and set a new password.

import * as api from "../api.js";
import { ErrorCode, Role } from "../constants.js";
import { h, heading, replace } from "../dom.js";
import { describe, fieldErrors } from "../errors.js";
import { clearErrors, field, formError, input, select, showErrors } from "../forms.js";
import { ROLE_WORDS } from "../format.js";

const FIELDS = ["email", "display_name", "password", "role"];

export async function render(view, _params, app) {
  const body = h("tbody");
  const problem = h("p", { class: "action-error", role: "alert", hidden: true });
  const status = h("p", { class: "count", role: "status", "aria-live": "polite" });

  async function load() {
    const clinicians = await api.listClinicians();
    replace(body, clinicians.map((c) => row(c)));
  }

  async function act(work, done) {
    problem.hidden = true;
    try {
      await work();
      status.textContent = done;
      await load();
    } catch (error) {
      if (error.status === 401) return;
      problem.textContent = describe(error, { thing: "clinician" });
      problem.hidden = false;
    }
  }

  function row(c) {
    const self = c.id === app.clinician.id;
    const toggle = h(
      "button",
      { type: "button", class: `button small ${c.active ? "danger" : "secondary"}` },
      c.active ? "Deactivate" : "Reactivate",
    );
    const outcome = c.active ? "deactivated: their sign-in ends now" : "active again";
    toggle.addEventListener("click", () =>
      act(
        () => api.changeClinician(c.id, { active: !c.active }),
        `${c.display_name} is ${outcome}.`,
      ),
    );
    const password = input({
      type: "password",
      autocomplete: "new-password",
      "aria-label": `New password for ${c.display_name}`,
      minlength: "10",
    });
    const reset = h("button", { type: "button", class: "button small secondary" }, "Set");
    reset.addEventListener("click", () => {
      if (password.value.length < 10) {
        problem.textContent = "A new password needs at least 10 characters.";
        problem.hidden = false;
        return;
      }
      act(
        () => api.resetPassword(c.id, password.value),
        `A new password is set for ${c.display_name}: tell it to them in person.`,
      );
    });
    return h(
      "tr",
      { dataset: { clinician: String(c.id) } },
      h("th", { scope: "row" }, c.display_name, self ? " (you)" : ""),
      h("td", {}, c.email),
      h("td", {}, ROLE_WORDS[c.role]),
      h(
        "td",
        {},
        h(
          "span",
          { class: "state-chip", dataset: { state: c.active ? "running" : "stopped" } },
          c.active ? "Active" : "Deactivated",
        ),
      ),
      h("td", {}, self ? h("span", { class: "hint" }, "Not your own account") : toggle),
      h("td", { class: "nowrap" }, password, " ", reset),
    );
  }

  const email = input({ type: "email", autocomplete: "off" });
  const name = input({ autocomplete: "off" });
  const password = input({ type: "password", autocomplete: "new-password" });
  const role = select(
    [
      [Role.clinician, ROLE_WORDS[Role.clinician]],
      [Role.admin, ROLE_WORDS[Role.admin]],
    ],
    Role.clinician,
  );
  const form = h(
    "form",
    { class: "panel form", novalidate: true, "aria-labelledby": "new-clinician-title" },
    h("h2", { id: "new-clinician-title" }, "Add a clinician"),
    formError(),
    h(
      "div",
      { class: "row" },
      field({ name: "display_name", label: "Name", control: name, required: true }),
      field({ name: "email", label: "Email", control: email, required: true }),
    ),
    h(
      "div",
      { class: "row" },
      field({
        name: "password",
        label: "First password",
        control: password,
        required: true,
        hint: "At least 10 characters; tell it to them in person.",
      }),
      field({ name: "role", label: "Role", control: role }),
    ),
    h(
      "div",
      { class: "actions" },
      h("button", { type: "submit", class: "button primary" }, "Add clinician"),
    ),
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    const fields = {
      email: email.value.trim(),
      display_name: name.value.trim(),
      password: password.value,
      role: role.value,
    };
    try {
      await api.createClinician(fields);
      status.textContent = `${fields.display_name} can now sign in.`;
      form.reset();
      await load();
    } catch (error) {
      if (error.status === 401) return;
      if (error.code === ErrorCode.invalid_input) {
        const { byField, rest } = fieldErrors(error, FIELDS);
        showErrors(form, byField, rest);
      } else if (error.code === ErrorCode.already_exists) {
        showErrors(form, new Map([["email", "A clinician with this email already exists."]]));
      } else showErrors(form, new Map(), [], describe(error, { thing: "clinician" }));
    }
  });

  view.append(
    h("div", { class: "view-head" }, heading("Clinicians")),
    h(
      "section",
      { class: "panel" },
      status,
      problem,
      h(
        "div",
        { class: "table-wrap" },
        h(
          "table",
          { class: "table clinicians" },
          h("caption", { class: "visually-hidden" }, "Clinicians"),
          h(
            "thead",
            {},
            h(
              "tr",
              {},
              ["Name", "Email", "Role", "Account", "Access", "New password"].map((label) =>
                h("th", { scope: "col" }, label),
              ),
            ),
          ),
          body,
        ),
      ),
    ),
    form,
  );
  await load();
}
