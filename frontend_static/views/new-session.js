// A new fitting session for a patient, asking first what a clinician decides: where the
// reaches come from, how many, and where θ starts. The method (personalizer) and its
// settings, and a simulation's seed, are under "Advanced", their defaults filled in.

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

export async function render(view, [id]) {
  const [patient, personalizers, limits] = await Promise.all([
    api.getPatient(id),
    api.listPersonalizers(),
    api.safeRange(),
  ]);
  const form = h("form", { class: "panel form new-session", novalidate: true });
  const radio = (name) => form.querySelector(`input[name="${name}"]:checked`)?.value;

  // --- task ---------------------------------------------------------------------------
  const taskChoice = choices({
    name: "task",
    legend: "Where the reaches come from",
    value: TaskKind.simulated,
    onchange: showTask,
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
  const subjectChoice = choices({
    name: "subject",
    legend: "Which simulated person",
    value: "A",
    onchange: showTask,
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

  // --- the run --------------------------------------------------------------------------
  const iterations = input({ type: "number", min: "1", max: "1000", step: "1", value: "150" });
  const seed = input({ type: "number", min: "0", step: "1", placeholder: "random" });
  const speed = input({
    type: "number",
    min: "0.1",
    max: "1000",
    step: "any",
    placeholder: "real time",
  });
  const stopWhenConfident = h("input", {
    type: "checkbox",
    id: "stop-when-confident",
    checked: true,
  });
  const range = safeRangeFields(limits, showTask);
  const last = patient.personalized_theta;
  const otherTheta = input({ type: "number", step: "0.01", value: "1.0" });
  const startChoice = choices({
    name: "start_theta",
    legend: "Start from",
    value: last === null ? "1.0" : "last",
    onchange: showTask,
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
  const otherThetaField = field({
    name: "start_theta",
    label: "Start θ",
    control: otherTheta,
    hint: "Within the session’s safe range.",
  });
  const otherThetaHint = otherThetaField.querySelector(".hint");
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
  const tuning = personalizerFields(personalizers);

  const advanced = h(
    "details",
    { class: "advanced" },
    h("summary", {}, "Advanced: the method and its settings"),
    tuning.element,
    seedField,
  );

  const submit = h("button", { type: "submit", class: "button primary big" }, "Create session");
  form.append(
    formError(),
    h(
      "div",
      { class: "form-columns" },
      h("div", {}, taskChoice, subjectChoice, custom.element, kinematicNote, connectedNote),
      h(
        "div",
        {},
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
        speedField,
        range.element,
        startChoice,
        otherThetaField,
      ),
    ),
    advanced,
    h(
      "div",
      { class: "actions" },
      submit,
      h("a", { class: "button secondary", href: `#/patients/${patient.id}` }, "Cancel"),
    ),
  );

  function showTask() {
    const task = radio("task");
    subjectChoice.hidden = task !== TaskKind.simulated;
    custom.element.hidden = !(task === TaskKind.simulated && radio("subject") === "custom");
    kinematicNote.hidden = task !== TaskKind.kinematic;
    connectedNote.hidden = task !== TaskKind.connected;
    speedField.hidden = task === TaskKind.connected;
    seedField.hidden = task === TaskKind.connected;
    otherThetaField.hidden = radio("start_theta") !== "other";
    const { low, high } = range.shown();
    otherTheta.min = String(low);
    otherTheta.max = String(high);
    otherThetaHint.textContent = `Within the session’s safe range, ${low} to ${high}.`;
  }

  /** The request body and the problems found before sending it. */
  function build() {
    const errors = new Map();
    const task = radio("task");
    const { personalizer, overrides } = tuning.read(errors);
    const body = { task, personalizer, stop_when_confident: stopWhenConfident.checked };
    if (Object.keys(overrides).length) body.personalizer_settings = overrides;
    const n = numberValue(iterations);
    if (n === null || !Number.isInteger(n) || n < 1 || n > 1000) {
      errors.set("iterations", "A whole number from 1 to 1000.");
    } else body.iterations = n;
    if (task !== TaskKind.connected) {
      const s = numberValue(seed);
      if (s !== null && !(Number.isInteger(s) && s >= 0)) {
        errors.set("seed", "A whole number, 0 or more (or empty).");
      } else if (s !== null) body.seed = s;
      const v = numberValue(speed);
      if (v !== null && !(v > 0 && v <= 1000)) {
        errors.set("speed", "More than 0 and at most 1000 reaches per second (or empty).");
      } else if (v !== null) body.speed = v;
    }
    if (task === TaskKind.simulated) {
      body.subject = radio("subject") === "custom" ? custom.read(errors) : radio("subject");
    }
    Object.assign(body, range.read(errors));
    const { low, high } = range.shown();
    if (radio("start_theta") === "1.0" && !(low <= 1.0 && 1.0 <= high)) {
      errors.set("start_theta", `θ 1.0 lies outside the range ${low} to ${high}: choose a θ in it.`);
    } else if (radio("start_theta") === "1.0") body.start_theta = 1.0;
    if (radio("start_theta") === "other") {
      const start = numberValue(otherTheta);
      if (start === null || !(start >= low && start <= high)) {
        errors.set("start_theta", `A θ from ${low} to ${high}.`);
      } else body.start_theta = start;
    }
    if ([...errors.keys()].some((k) => k === "seed" || k.startsWith("personalizer_settings."))) {
      advanced.open = true;
    }
    return { body, errors };
  }

  function refused(error) {
    if (error.code === ErrorCode.invalid_range) {
      showErrors(form, new Map(), [], `The safe range was not accepted: ${describe(error)}`);
    } else if (error.code === ErrorCode.invalid_settings) {
      advanced.open = true;
      tuning.refused(describe(error));
      showErrors(form, new Map(), [], "The personalizer settings were not accepted: see below.");
    } else if (error.status === 422) {
      const { byField, rest } = fieldErrors(error, FIELDS);
      if ([...byField.keys()].some((k) => k === "seed" || k.startsWith("personalizer"))) {
        advanced.open = true;
      }
      showErrors(form, custom.place(byField), rest.map(symbols));
    } else {
      showErrors(form, new Map(), [], describe(error, { thing: "patient" }));
    }
  }

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    const { body, errors } = build();
    if (errors.size) return showErrors(form, errors);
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
      if (error.status !== 401) refused(error);
    }
  });

  view.append(
    patientCrumbs(patient, "New session"),
    heading(`New session for ${patient.code}`),
    form,
  );
  showTask();
}
