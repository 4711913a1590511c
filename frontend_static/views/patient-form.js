// Create or edit a patient: code, name, the amputation (side, level, measured residual limb),
// the prosthesis (model, serial), the kinematic model's segment lengths (labelled as such, with
// the server's own limits, read from its OpenAPI schema), notes. Each field's problem is shown
// next to it, whether the browser or the server found it.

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

function form(view, app, patient, limits) {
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
  const level = select(LEVELS, patient?.amputation_level ?? "");
  const lengths = Object.fromEntries(
    LENGTHS.map((key) => [key, lengthInput(patient?.[key], limits[key])]),
  );
  const model = input({ value: patient?.prosthesis_model ?? "", maxlength: "100" });
  const serial = input({ value: patient?.prosthesis_serial ?? "", maxlength: "64" });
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
    amputationFields(side, level, lengths.residual_limb_cm, limits),
    prosthesisFields(model, serial),
    modelFields(lengths, limits),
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
    for (const [fieldName, control] of Object.entries(lengths)) {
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

  function body() {
    const fields = {
      display_name: name.value.trim() || null,
      side: side.value || null,
      amputation_level: level.value || null,
      residual_limb_cm: numberValue(lengths.residual_limb_cm),
      prosthesis_model: model.value.trim() || null,
      prosthesis_serial: serial.value.trim() || null,
      upper_arm_cm: numberValue(lengths.upper_arm_cm),
      forearm_cm: numberValue(lengths.forearm_cm),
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
      } else if (error.code === ErrorCode.already_exists && !editing) {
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
