// Create or edit a patient: code, name, side, segment lengths, notes. Each field's problem is
// shown next to it, whether the browser or the server found it.

import * as api from "../api.js";
import { h, heading } from "../dom.js";
import { describe, fieldErrors } from "../errors.js";
import { clearErrors, field, formError, input, numberValue, select, showErrors } from "../forms.js";

const CODE = /^[A-Za-z0-9][\w.-]*$/;
const CODE_RULE = "Letters, digits, “.”, “_” and “-”, starting with a letter or digit.";
const PATTERNS = { code: `Not a valid code. ${CODE_RULE}` };
const FIELDS = ["code", "display_name", "side", "upper_arm_cm", "forearm_cm", "notes"];
const SEGMENT = { min: 10, max: 80 };

export function renderNew(view, _params, app) {
  return form(view, app, null);
}

export async function renderEdit(view, [id], app) {
  return form(view, app, await api.getPatient(id));
}

function segmentInput(value) {
  return input({
    type: "number",
    inputmode: "decimal",
    step: "0.1",
    min: String(SEGMENT.min + 0.1),
    max: String(SEGMENT.max - 0.1),
    value: value ?? "",
  });
}

function form(view, app, patient) {
  const editing = patient !== null;
  const code = input({ value: patient?.code ?? "", maxlength: "64", spellcheck: "false" });
  const name = input({ value: patient?.display_name ?? "", maxlength: "200" });
  const side = select(
    [
      ["", "Not recorded"],
      ["left", "Left"],
      ["right", "Right"],
    ],
    patient?.side ?? "",
  );
  const upperArm = segmentInput(patient?.upper_arm_cm);
  const forearm = segmentInput(patient?.forearm_cm);
  const notes = h("textarea", { rows: "4", maxlength: "5000" });
  notes.value = patient?.notes ?? "";
  const submit = h(
    "button",
    { type: "submit", class: "button primary" },
    editing ? "Save changes" : "Create patient",
  );
  const cancel = h(
    "a",
    { class: "button secondary", href: editing ? `#/patients/${patient.id}` : "#/patients" },
    "Cancel",
  );

  const element = h(
    "form",
    { class: "panel form", novalidate: true },
    formError(),
    editing
      ? h(
          "div",
          { class: "field" },
          h("span", { class: "label" }, "Code"),
          h(
            "p",
            { class: "static" },
            patient.code,
            h("span", { class: "hint" }, " (a patient’s code cannot be changed)"),
          ),
        )
      : field({
          name: "code",
          label: "Code",
          control: code,
          required: true,
          hint: `Pseudonymous. ${CODE_RULE}`,
        }),
    field({
      name: "display_name",
      label: "Name",
      control: name,
      hint: "Optional: leave empty to keep the record pseudonymous.",
    }),
    field({ name: "side", label: "Side of the prosthesis", control: side }),
    h(
      "div",
      { class: "row" },
      field({
        name: "upper_arm_cm",
        label: "Upper arm, cm",
        control: upperArm,
        hint: "Residual limb, shoulder to elbow (10–80 cm).",
      }),
      field({
        name: "forearm_cm",
        label: "Forearm, cm",
        control: forearm,
        hint: "Prosthesis, elbow to hand centre (10–80 cm).",
      }),
    ),
    field({ name: "notes", label: "Notes", control: notes, wide: true }),
    h("div", { class: "actions" }, submit, cancel),
  );

  function check() {
    const errors = new Map();
    if (!editing) {
      const value = code.value.trim();
      if (!value) errors.set("code", "Required.");
      else if (!CODE.test(value)) errors.set("code", PATTERNS.code);
    }
    for (const [fieldName, control] of [
      ["upper_arm_cm", upperArm],
      ["forearm_cm", forearm],
    ]) {
      const value = numberValue(control);
      if (control.validity.badInput || Number.isNaN(value))
        errors.set(fieldName, "Enter a number of centimetres.");
      else if (value !== null && !(value > SEGMENT.min && value < SEGMENT.max)) {
        errors.set(fieldName, `Must be more than ${SEGMENT.min} and less than ${SEGMENT.max} cm.`);
      }
    }
    return errors;
  }

  function body() {
    const fields = {
      display_name: name.value.trim() || null,
      side: side.value || null,
      upper_arm_cm: numberValue(upperArm),
      forearm_cm: numberValue(forearm),
      notes: notes.value.trim() || null,
    };
    if (editing) return fields;
    const created = { code: code.value.trim() };
    for (const [key, value] of Object.entries(fields)) if (value !== null) created[key] = value;
    return created;
  }

  element.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(element);
    const errors = check();
    if (errors.size) return showErrors(element, errors);
    submit.disabled = true;
    try {
      const saved = editing
        ? await api.updatePatient(patient.id, body())
        : await api.createPatient(body());
      app.go(`#/patients/${saved.id}`);
    } catch (error) {
      submit.disabled = false;
      if (error.status === 422) {
        const { byField, rest } = fieldErrors(error, FIELDS, PATTERNS);
        showErrors(element, byField, rest);
      } else if (error.code === "already-exists" && !editing) {
        const taken = describe(error, { thing: "patient", value: body().code });
        showErrors(element, new Map([["code", taken]]));
      } else if (error.status !== 401) {
        showErrors(element, new Map(), [], describe(error, { thing: "patient" }));
      }
    }
  });

  view.append(
    h(
      "nav",
      { class: "crumbs", "aria-label": "Breadcrumb" },
      h("a", { href: "#/patients" }, "Patients"),
      editing ? [" › ", h("a", { href: `#/patients/${patient.id}` }, patient.code)] : null,
    ),
    heading(editing ? `Edit patient ${patient.code}` : "New patient"),
    element,
  );
  (editing ? name : code).focus();
}
