// Create or edit a patient: code, name, the amputation (side, level, measured residual limb),
// the prosthesis (model, serial), the kinematic model's segment lengths (labelled as such, with
// the server's own limits, read from its OpenAPI schema), notes. Each field's problem is shown
// next to it, whether the browser or the server found it.
//
// The form is built once from its controls (`controls`), checked in the browser (`check`),
// read into the request body (`requestBody`) and sent through api.js (`save`).

import * as api from "../api.js";
import { ErrorCode } from "../constants.js";
import { h, heading } from "../dom.js";
import { describe, fieldErrors } from "../errors.js";
import { clearErrors, field, formError, input, numberValue, select, showErrors } from "../forms.js";

const CODE = /^[A-Za-z0-9][\w.-]*$/;
const CODE_RULE = "Letters, digits, “.”, “_” and “-”, starting with a letter or digit.";
const PATTERNS = { code: `Not a valid code. ${CODE_RULE}` };
const FIELDS = [
  "code",
  "display_name",
  "side",
  "amputation_level",
  "residual_limb_cm",
  "prosthesis_model",
  "prosthesis_serial",
  "upper_arm_cm",
  "forearm_cm",
  "notes",
];
const LENGTHS = ["residual_limb_cm", "upper_arm_cm", "forearm_cm"];
const LEVELS = [
  ["", "Not recorded"],
  ["transhumeral", "Transhumeral"],
  ["elbow-disarticulation", "Elbow disarticulation"],
  ["shoulder-disarticulation", "Shoulder disarticulation"],
];

export async function renderNew(view, _params, app) {
  return form(view, app, null, await api.patientLimits());
}

export async function renderEdit(view, [id], app) {
  const [patient, limits] = await Promise.all([api.getPatient(id), api.patientLimits()]);
  return form(view, app, patient, limits);
}

function lengthInput(value, [min, max]) {
  return input({
    type: "number",
    inputmode: "decimal",
    step: "0.1",
    min: String(min),
    max: String(max),
    value: value ?? "",
  });
}

/** The form's controls, filled from `patient` (null: a new one). */
function controls(patient, limits) {
  const notes = h("textarea", { rows: "4", maxlength: "5000" });
  notes.value = patient?.notes ?? "";
  return {
    code: input({ value: patient?.code ?? "", maxlength: "64", spellcheck: "false" }),
    name: input({ value: patient?.display_name ?? "", maxlength: "200" }),
    side: select(
      [
        ["", "Not recorded"],
        ["left", "Left"],
        ["right", "Right"],
      ],
      patient?.side ?? "",
    ),
    level: select(LEVELS, patient?.amputation_level ?? ""),
    lengths: Object.fromEntries(
      LENGTHS.map((key) => [key, lengthInput(patient?.[key], limits[key])]),
    ),
    model: input({ value: patient?.prosthesis_model ?? "", maxlength: "100" }),
    serial: input({ value: patient?.prosthesis_serial ?? "", maxlength: "64" }),
    notes,
    submit: h(
      "button",
      { type: "submit", class: "button primary" },
      patient ? "Save changes" : "Create patient",
    ),
  };
}

/** The code: a field for a new patient, a fixed line for one being edited. */
function codeField(patient, code) {
  if (!patient) {
    return field({
      name: "code",
      label: "Code",
      control: code,
      required: true,
      hint: `Pseudonymous. ${CODE_RULE}`,
    });
  }
  return h(
    "div",
    { class: "field" },
    h("span", { class: "label" }, "Code"),
    h(
      "p",
      { class: "static" },
      patient.code,
      h("span", { class: "hint" }, " (a patient’s code cannot be changed)"),
    ),
  );
}

function formElement(patient, c, limits) {
  const cancel = h(
    "a",
    { class: "button secondary", href: patient ? `#/patients/${patient.id}` : "#/patients" },
    "Cancel",
  );
  return h(
    "form",
    { class: "panel form", novalidate: true },
    formError(),
    codeField(patient, c.code),
    field({
      name: "display_name",
      label: "Name",
      control: c.name,
      hint: "Optional: leave empty to keep the record pseudonymous.",
    }),
    amputationFields(c.side, c.level, c.lengths.residual_limb_cm, limits),
    prosthesisFields(c.model, c.serial),
    modelFields(c.lengths, limits),
    field({ name: "notes", label: "Notes", control: c.notes, wide: true }),
    h("div", { class: "actions" }, c.submit, cancel),
  );
}

/** The problems the browser finds before sending: the code (when new), the lengths. */
function check(c, editing, limits) {
  const errors = new Map();
  if (!editing) {
    const value = c.code.value.trim();
    if (!value) errors.set("code", "Required.");
    else if (!CODE.test(value)) errors.set("code", PATTERNS.code);
  }
  for (const [fieldName, control] of Object.entries(c.lengths)) {
    const value = numberValue(control);
    const [min, max] = limits[fieldName];
    if (control.validity.badInput || Number.isNaN(value))
      errors.set(fieldName, "Enter a number of centimetres.");
    else if (value !== null && !(value >= min && value <= max)) {
      errors.set(fieldName, `Must be ${min} to ${max} cm.`);
    }
  }
  return errors;
}

/** The body to send: every field for a change (null clears one), the filled ones and the
 * code for a new patient. */
function requestBody(c, editing) {
  const fields = {
    display_name: c.name.value.trim() || null,
    side: c.side.value || null,
    amputation_level: c.level.value || null,
    residual_limb_cm: numberValue(c.lengths.residual_limb_cm),
    prosthesis_model: c.model.value.trim() || null,
    prosthesis_serial: c.serial.value.trim() || null,
    upper_arm_cm: numberValue(c.lengths.upper_arm_cm),
    forearm_cm: numberValue(c.lengths.forearm_cm),
    notes: c.notes.value.trim() || null,
  };
  if (editing) return fields;
  const created = { code: c.code.value.trim() };
  for (const [key, value] of Object.entries(fields)) if (value !== null) created[key] = value;
  return created;
}

/** The server's refusal, said next to the field it concerns where it concerns one. */
function showRefusal(element, error, editing, body) {
  if (error.status === 422) {
    const { byField, rest } = fieldErrors(error, FIELDS, PATTERNS);
    showErrors(element, byField, rest);
  } else if (error.code === ErrorCode.already_exists && !editing) {
    const taken = describe(error, { thing: "patient", value: body.code });
    showErrors(element, new Map([["code", taken]]));
  } else if (error.status !== 401) {
    showErrors(element, new Map(), [], describe(error, { thing: "patient" }));
  }
}

/** Create or change the patient, then open their page. */
async function save(app, element, patient, c) {
  const body = requestBody(c, patient !== null);
  c.submit.disabled = true;
  try {
    const saved = patient
      ? await api.updatePatient(patient.id, body)
      : await api.createPatient(body);
    app.go(`#/patients/${saved.id}`);
  } catch (error) {
    c.submit.disabled = false;
    showRefusal(element, error, patient !== null, body);
  }
}

function form(view, app, patient, limits) {
  const editing = patient !== null;
  const c = controls(patient, limits);
  const element = formElement(patient, c, limits);
  element.addEventListener("submit", (event) => {
    event.preventDefault();
    clearErrors(element);
    const errors = check(c, editing, limits);
    if (errors.size) return showErrors(element, errors);
    return save(app, element, patient, c);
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
  (editing ? c.name : c.code).focus();
}

function amputationFields(side, level, residualLimb, limits) {
  const [min, max] = limits.residual_limb_cm;
  return h(
    "fieldset",
    { class: "group" },
    h("legend", {}, "Amputation"),
    h(
      "div",
      { class: "row" },
      field({ name: "side", label: "Side", control: side }),
      field({ name: "amputation_level", label: "Level", control: level }),
      field({
        name: "residual_limb_cm",
        label: "Residual limb, cm",
        control: residualLimb,
        hint: `Measured, acromion to the end of the residual limb (${min}–${max} cm).`,
      }),
    ),
  );
}

function prosthesisFields(model, serial) {
  return h(
    "fieldset",
    { class: "group" },
    h("legend", {}, "Prosthesis"),
    h(
      "div",
      { class: "row" },
      field({ name: "prosthesis_model", label: "Model", control: model }),
      field({
        name: "prosthesis_serial",
        label: "Serial number",
        control: serial,
        hint: "Where an accepted θ is sent.",
      }),
    ),
  );
}

function modelFields(lengths, limits) {
  const range = (key) => `${limits[key][0]}–${limits[key][1]} cm`;
  return h(
    "fieldset",
    { class: "group" },
    h("legend", {}, "Kinematic model (simulated arm and 3D view)"),
    h(
      "p",
      { class: "hint" },
      "The model’s segment lengths, not the residual limb: within an adult arm’s range.",
    ),
    h(
      "div",
      { class: "row" },
      field({
        name: "upper_arm_cm",
        label: "Model upper arm, cm",
        control: lengths.upper_arm_cm,
        hint: `Shoulder to elbow (${range("upper_arm_cm")}).`,
      }),
      field({
        name: "forearm_cm",
        label: "Model forearm, cm",
        control: lengths.forearm_cm,
        hint: `Elbow to hand centre (${range("forearm_cm")}).`,
      }),
    ),
  );
}
