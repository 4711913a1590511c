// The clinicians screen (admins only): everyone with an account, a form to add one, and per
// clinician: deactivate or reactivate, and set a new password.
//
// The page is built once; `load` replaces the table's rows from the server's list, and
// `act` runs one change through api.js and says in the page's messages how it went.

import * as api from "../api.js";
import { ErrorCode, Role } from "../constants.js";
import { h, heading, replace, table } from "../dom.js";
import { describe, fieldErrors } from "../errors.js";
import { clearErrors, field, formError, input, select, showErrors } from "../forms.js";
import { ROLE_WORDS } from "../format.js";

const FIELDS = ["email", "display_name", "password", "role"];
const COLUMNS = ["Name", "Email", "Role", "Account", "Access", "New password"];

/** What was done (a status) and what went wrong (an alert), said in place. */
function messages() {
  const status = h("p", { class: "count", role: "status", "aria-live": "polite" });
  const problem = h("p", { class: "action-error", role: "alert", hidden: true });
  return {
    elements: [status, problem],
    done(words) {
      status.textContent = words;
    },
    failed(words) {
      problem.textContent = words;
      problem.hidden = false;
    },
    clear() {
      problem.hidden = true;
    },
  };
}

/** Every clinician of the clinic, as the table's rows. */
async function load(page) {
  const clinicians = await api.listClinicians();
  replace(page.body, clinicians.map((c) => clinicianRow(page, c)));
}

/** Run one change (`work`), then say `done` and reload the rows, or say why it failed. */
async function act(page, work, done) {
  page.say.clear();
  try {
    await work();
    page.say.done(done);
    await load(page);
  } catch (error) {
    if (error.status !== 401) page.say.failed(describe(error, { thing: "clinician" }));
  }
}

/** Deactivate an active clinician (their sign-in ends), reactivate a deactivated one. */
function accessButton(page, c) {
  const outcome = c.active ? "deactivated: their sign-in ends now" : "active again";
  return h(
    "button",
    {
      type: "button",
      class: `button small ${c.active ? "danger" : "secondary"}`,
      onclick: () =>
        act(
          page,
          () => api.changeClinician(c.id, { active: !c.active }),
          `${c.display_name} is ${outcome}.`,
        ),
    },
    c.active ? "Deactivate" : "Reactivate",
  );
}

/** A new password for `c`, at least 10 characters, set by the admin. */
function passwordControls(page, c) {
  const password = input({
    type: "password",
    autocomplete: "new-password",
    "aria-label": `New password for ${c.display_name}`,
    minlength: "10",
  });
  const set = () => {
    if (password.value.length < 10) {
      return page.say.failed("A new password needs at least 10 characters.");
    }
    return act(
      page,
      () => api.resetPassword(c.id, password.value),
      `A new password is set for ${c.display_name}: tell it to them in person.`,
    );
  };
  return [
    password,
    " ",
    h("button", { type: "button", class: "button small secondary", onclick: set }, "Set"),
  ];
}

function clinicianRow(page, c) {
  const self = c.id === page.me;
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
    h(
      "td",
      {},
      self ? h("span", { class: "hint" }, "You cannot deactivate yourself") : accessButton(page, c),
    ),
    h("td", { class: "nowrap" }, passwordControls(page, c)),
  );
}

/** The form that adds a clinician; `read` gives its fields as the API takes them. */
function newClinicianForm() {
  const email = input({ type: "email", autocomplete: "off" });
  const name = input({ autocomplete: "off" });
  const password = input({ type: "password", autocomplete: "new-password" });
  const role = select(
    [Role.clinician, Role.admin].map((r) => [r, ROLE_WORDS[r]]),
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
  const read = () => ({
    email: email.value.trim(),
    display_name: name.value.trim(),
    password: password.value,
    role: role.value,
  });
  return { form, read };
}

/** The server's refusal of a new clinician, said where it belongs. */
function showRefusal(form, error) {
  if (error.code === ErrorCode.invalid_input) {
    const { byField, rest } = fieldErrors(error, FIELDS);
    showErrors(form, byField, rest);
  } else if (error.code === ErrorCode.already_exists) {
    showErrors(form, new Map([["email", "A clinician with this email already exists."]]));
  } else showErrors(form, new Map(), [], describe(error, { thing: "clinician" }));
}

async function addClinician(page, form, fields) {
  clearErrors(form);
  try {
    await api.createClinician(fields);
    page.say.done(`${fields.display_name} can now sign in.`);
    form.reset();
    await load(page);
  } catch (error) {
    if (error.status !== 401) showRefusal(form, error);
  }
}

export async function render(view, _params, app) {
  const page = { body: h("tbody"), say: messages(), me: app.clinician.id };
  const adding = newClinicianForm();
  adding.form.addEventListener("submit", (event) => {
    event.preventDefault();
    addClinician(page, adding.form, adding.read());
  });
  view.append(
    h("div", { class: "view-head" }, heading("Clinicians")),
    h(
      "section",
      { class: "panel" },
      page.say.elements,
      h("div", { class: "table-wrap" }, table("clinicians", "Clinicians", COLUMNS, page.body)),
    ),
    adding.form,
  );
  await load(page);
}
