// A new fitting session for a patient, asking first what a clinician decides: where the
// reaches come from, how many, and where θ starts. The method (personalizer) and its
// settings, and a simulation's seed, are under "Advanced", their defaults filled in.
//
// The form is built once from its parts (where the reaches come from, the run, where θ
// starts); `showChoices` shows and hides what the choices ask for, `readBody` reads the
// request body from it.

import * as api from "../api.js";
import { ErrorCode, TaskKind } from "../constants.js";
import { h, heading, patientCrumbs } from "../dom.js";
import { describe, fieldErrors } from "../errors.js";
import { number, theta } from "../format.js";
import {
  choices,
  clearErrors,
  field,
  formError,
  input,
  numberValue,
  showErrors,
} from "../forms.js";
import { rememberDeviceToken } from "./device.js";
import { personalizerFields } from "./personalizer-fields.js";
import { safeRangeFields } from "./safe-range-fields.js";
import { SUBJECT_FIELDS, subjectFields, symbols } from "./subject-fields.js";

const FIELDS = [
  "task",
  "personalizer",
  "iterations",
  "seed",
  "speed",
  "start_theta",
  "theta_min",
  "theta_max",
  "max_step",
  ...SUBJECT_FIELDS,
];

function segment(cm) {
  return cm ? `${number(cm)} cm` : "not recorded (default used)";
}

/** Where the reaches come from: the task, which simulated person, and a note for each. */
function taskFields(patient, onchange) {
  const task = choices({
    name: "task",
    legend: "Where the reaches come from",
    value: TaskKind.simulated,
    onchange,
    options: [
      {
        value: TaskKind.connected,
        label: "The patient, on a connected device",
        hint: "(a VR application or device sends each reach)",
      },
      {
        value: TaskKind.simulated,
        label: "A simulated person",
        hint: "(to practise or demonstrate: a model of a study participant)",
      },
      {
        value: TaskKind.kinematic,
        label: "A simulated arm",
        hint: "(a moving model arm with this patient’s segment lengths, shown in 3D)",
      },
    ],
  });
  const subject = choices({
    name: "subject",
    legend: "Which simulated person",
    value: "A",
    onchange,
    options: [
      { value: "A", label: "Study participant A", hint: "(modelled from the published study)" },
      { value: "B", label: "Study participant B", hint: "(a harder one to fit)" },
      { value: "custom", label: "Your own model", hint: "(research: enter its parameters)" },
    ],
  });
  const custom = subjectFields();
  const kinematicNote = h(
    "p",
    { class: "notice" },
    `The arm uses this patient’s segment lengths: upper arm ${segment(patient.upper_arm_cm)}, ` +
      `forearm ${segment(patient.forearm_cm)}.`,
  );
  const connectedNote = h(
    "p",
    { class: "notice" },
    "After you create the session, the device token and the address the device connects to " +
      "are shown once, on the session’s page.",
  );
  const element = h("div", {}, task, subject, custom.element, kinematicNote, connectedNote);
  return { element, subject, custom, kinematicNote, connectedNote };
}

/** How many reaches, how fast, with which seed, and whether to stop once confident. */
function runFields() {
  const iterations = input({ type: "number", min: "1", max: "1000", step: "1", value: "150" });
  const seed = input({ type: "number", min: "0", step: "1", placeholder: "random" });
  const speed = input({
    type: "number",
    min: "0.1",
    max: "1000",
    step: "any",
    placeholder: "real time",
  });
  const stopWhenConfident = h("input", { type: "checkbox", id: "stop-when-confident", checked: true });
  const elements = [
    field({
      name: "iterations",
      label: "Number of reaches",
      control: iterations,
      hint:
        "1 to 1000. A reach takes 2–2.5 s: 150 reaches, with rests, take 30 to 60 minutes. " +
        "A failed reach is repeated.",
    }),
    h(
      "div",
      { class: "field checkbox" },
      stopWhenConfident,
      h(
        "label",
        { for: "stop-when-confident" },
        "Stop when confident: end early once the result is confident",
      ),
    ),
  ];
  const speedField = field({
    name: "speed",
    label: "Speed, reaches per second",
    control: speed,
    hint: "Empty: real time (one reach every 2–2.5 s).",
  });
  const seedField = field({
    name: "seed",
    label: "Seed",
    control: seed,
    hint: "The same seed replays the same simulated person exactly. Empty: a random one.",
  });
  return { iterations, seed, speed, stopWhenConfident, elements, speedField, seedField };
}

/** Where θ starts: the patient's accepted θ, 1.0, or another inside the safe range. */
function startFields(patient, onchange) {
  const last = patient.personalized_theta;
  const other = input({ type: "number", step: "0.01", value: "1.0" });
  const choice = choices({
    name: "start_theta",
    legend: "Start from",
    value: last === null ? "1.0" : "last",
    onchange,
    options: [
      {
        value: "last",
        label:
          last === null
            ? "The patient’s accepted θ (none yet)"
            : `The patient’s accepted θ, ${theta(last)}, confirming it`,
        disabled: last === null,
      },
      { value: "1.0", label: "θ 1.0", hint: "(the elbow moves as fast as the shoulder)" },
      { value: "other", label: "Another θ" },
    ],
  });
  const otherField = field({
    name: "start_theta",
    label: "Start θ",
    control: other,
    hint: "Within the session’s safe range.",
  });
  return { choice, other, otherField, otherHint: otherField.querySelector(".hint") };
}

/** Every part of the form, built once, in `form`. */
function buildForm(form, { patient, personalizers, limits }, onchange) {
  const parts = {
    task: taskFields(patient, onchange),
    run: runFields(),
    range: safeRangeFields(limits, onchange),
    start: startFields(patient, onchange),
    tuning: personalizerFields(personalizers),
    submit: h("button", { type: "submit", class: "button primary big" }, "Create session"),
  };
  parts.advanced = h(
    "details",
    { class: "advanced" },
    h("summary", {}, "Advanced: the method and its settings"),
    parts.tuning.element,
    parts.run.seedField,
  );
  form.append(
    formError(),
    h(
      "div",
      { class: "form-columns" },
      parts.task.element,
      h(
        "div",
        {},
        parts.run.elements,
        parts.run.speedField,
        parts.range.element,
        parts.start.choice,
        parts.start.otherField,
      ),
    ),
    parts.advanced,
    h(
      "div",
      { class: "actions" },
      parts.submit,
      h("a", { class: "button secondary", href: `#/patients/${patient.id}` }, "Cancel"),
    ),
  );
  return parts;
}

/** Show what the choices (`radio(name)`: the chosen value) ask for, hide the rest. */
function showChoices(parts, radio) {
  const task = radio("task");
  const { subject, custom, kinematicNote, connectedNote } = parts.task;
  subject.hidden = task !== TaskKind.simulated;
  custom.element.hidden = !(task === TaskKind.simulated && radio("subject") === "custom");
  kinematicNote.hidden = task !== TaskKind.kinematic;
  connectedNote.hidden = task !== TaskKind.connected;
  parts.run.speedField.hidden = task === TaskKind.connected;
  parts.run.seedField.hidden = task === TaskKind.connected;
  const { other, otherField, otherHint } = parts.start;
  otherField.hidden = radio("start_theta") !== "other";
  const { low, high } = parts.range.shown();
  other.min = String(low);
  other.max = String(high);
  otherHint.textContent = `Within the session’s safe range, ${low} to ${high}.`;
}

/** A simulation's seed and speed into `body`, their problems into `errors`. */
function readSimulation(run, body, errors) {
  const s = numberValue(run.seed);
  if (s !== null && !(Number.isInteger(s) && s >= 0)) {
    errors.set("seed", "A whole number, 0 or more (or empty).");
  } else if (s !== null) body.seed = s;
  const v = numberValue(run.speed);
  if (v !== null && !(v > 0 && v <= 1000)) {
    errors.set("speed", "More than 0 and at most 1000 reaches per second (or empty).");
  } else if (v !== null) body.speed = v;
}

/** The start θ into `body` (none: the patient's accepted θ), its problems into `errors`. */
function readStart(parts, chosen, body, errors) {
  const { low, high } = parts.range.shown();
  if (chosen === "1.0" && !(low <= 1.0 && 1.0 <= high)) {
    errors.set("start_theta", `θ 1.0 lies outside the range ${low} to ${high}: choose a θ in it.`);
  } else if (chosen === "1.0") body.start_theta = 1.0;
  if (chosen === "other") {
    const start = numberValue(parts.start.other);
    if (start === null || !(start >= low && start <= high)) {
      errors.set("start_theta", `A θ from ${low} to ${high}.`);
    } else body.start_theta = start;
  }
}

/** The request body and the problems found before sending it. */
function readBody(parts, radio) {
  const errors = new Map();
  const task = radio("task");
  const { personalizer, overrides } = parts.tuning.read(errors);
  const body = { task, personalizer, stop_when_confident: parts.run.stopWhenConfident.checked };
  if (Object.keys(overrides).length) body.personalizer_settings = overrides;
  const n = numberValue(parts.run.iterations);
  if (n === null || !Number.isInteger(n) || n < 1 || n > 1000) {
    errors.set("iterations", "A whole number from 1 to 1000.");
  } else body.iterations = n;
  if (task !== TaskKind.connected) readSimulation(parts.run, body, errors);
  if (task === TaskKind.simulated) {
    const subject = radio("subject");
    body.subject = subject === "custom" ? parts.task.custom.read(errors) : subject;
  }
  Object.assign(body, parts.range.read(errors));
  readStart(parts, radio("start_theta"), body, errors);
  if ([...errors.keys()].some((k) => k === "seed" || k.startsWith("personalizer_settings."))) {
    parts.advanced.open = true;
  }
  return { body, errors };
}

/** The server's refusal, said where it belongs. */
function showRefusal(form, parts, error) {
  if (error.code === ErrorCode.invalid_range) {
    showErrors(form, new Map(), [], `The safe range was not accepted: ${describe(error)}`);
  } else if (error.code === ErrorCode.invalid_settings) {
    parts.advanced.open = true;
    parts.tuning.refused(describe(error));
    showErrors(form, new Map(), [], "The personalizer settings were not accepted: see below.");
  } else if (error.status === 422) {
    const { byField, rest } = fieldErrors(error, FIELDS);
    if ([...byField.keys()].some((k) => k === "seed" || k.startsWith("personalizer"))) {
      parts.advanced.open = true;
    }
    showErrors(form, parts.task.custom.place(byField), rest.map(symbols));
  } else {
    showErrors(form, new Map(), [], describe(error, { thing: "patient" }));
  }
}

/** Create the session from `body`, then open its page (a connected one with its token). */
async function create(form, parts, patient, body) {
  const { submit } = parts;
  submit.disabled = true;
  submit.textContent = "Creating…";
  try {
    const session = await api.createSession(patient.id, body);
    if (session.task === TaskKind.connected) {
      rememberDeviceToken(session.id, await api.issueDeviceToken(session.id));
    }
    location.hash = `#/sessions/${session.id}`;
  } catch (error) {
    submit.disabled = false;
    submit.textContent = "Create session";
    if (error.status !== 401) showRefusal(form, parts, error);
  }
}

export async function render(view, [id]) {
  const [patient, personalizers, limits] = await Promise.all([
    api.getPatient(id),
    api.listPersonalizers(),
    api.safeRange(),
  ]);
  const form = h("form", { class: "panel form new-session", novalidate: true });
  const radio = (name) => form.querySelector(`input[name="${name}"]:checked`)?.value;
  const parts = buildForm(form, { patient, personalizers, limits }, () => showChoices(parts, radio));
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    clearErrors(form);
    const { body, errors } = readBody(parts, radio);
    if (errors.size) return showErrors(form, errors);
    return create(form, parts, patient, body);
  });
  view.append(
    patientCrumbs(patient, "New session"),
    heading(`New session for ${patient.code}`),
    form,
  );
  showChoices(parts, radio);
}
