// The record of a real patient on their page: who they are, the amputation (side, level, the
// measured residual limb), the prosthesis (model, serial) and the θ it has held since when;
// the kinematic model's segment lengths apart, labelled as the model's.

import * as api from "../api.js";
import { h, replace } from "../dom.js";
import { dateTime, number, SIDE_WORDS, theta } from "../format.js";

const LEVEL_WORDS = {
  transhumeral: "transhumeral",
  "elbow-disarticulation": "elbow disarticulation",
  "shoulder-disarticulation": "shoulder disarticulation",
};
const NONE = "Not recorded";

const cm = (value) => (value === null || value === undefined ? NONE : `${number(value)} cm`);

/** The record as a definition list. */
export function recordList(patient) {
  const side = SIDE_WORDS[patient.side];
  const level = LEVEL_WORDS[patient.amputation_level];
  const amputation = [side, level].filter(Boolean).join(", ") || NONE;
  const prosthesis = [patient.prosthesis_model, patient.prosthesis_serial && `serial ${patient.prosthesis_serial}`]
    .filter(Boolean)
    .join(", ");
  return h(
    "dl",
    { class: "record" },
    item("Name", patient.display_name ?? NONE),
    item("Amputation", amputation),
    item("Residual limb", cm(patient.residual_limb_cm)),
    item("Prosthesis", prosthesis || NONE),
    item(
      "Model segments",
      patient.upper_arm_cm || patient.forearm_cm
        ? `upper arm ${cm(patient.upper_arm_cm)}, forearm ${cm(patient.forearm_cm)} (kinematic model)`
        : NONE,
    ),
    item("Added", dateTime(patient.created_at)),
    patient.notes ? item("Notes", patient.notes, "notes") : null,
  );
}

function item(label, value, cls) {
  return h("div", { class: cls }, h("dt", {}, label), h("dd", {}, value));
}

/** The θ on the patient's prosthesis since when, newest first (filled once it loads). */
export function prosthesisPanel(patient) {
  const body = h("div", {}, h("p", { class: "muted" }, "Loading…"));
  const panel = h(
    "section",
    { class: "panel prosthesis-history", "aria-labelledby": "prosthesis-title" },
    h("h2", { id: "prosthesis-title" }, "θ on the prosthesis"),
    body,
  );
  api
    .prosthesisHistory(patient.id)
    .then((history) => replace(body, historyTable(history)))
    .catch(() => replace(body, h("p", { class: "action-error" }, "The history could not be loaded.")));
  return panel;
}

function historyTable(history) {
  if (!history.length) {
    return h("p", { class: "muted" }, "No θ sent to a prosthesis yet: accept a result, then send it.");
  }
  const rows = [...history].reverse().map((c, k) =>
    h(
      "tr",
      { dataset: { configuration: c.id } },
      h("td", { class: "num theta" }, theta(c.theta)),
      h("td", {}, c.serial),
      h("td", {}, dateTime(c.acknowledged_at), k === 0 ? " (now)" : ""),
      h("td", {}, h("a", { href: `#/sessions/${c.session_id}` }, `session ${c.session_id}`)),
    ),
  );
  return h(
    "table",
    { class: "data" },
    h(
      "thead",
      {},
      h("tr", {}, ["θ", "Prosthesis serial", "Since", "Accepted from"].map((t) => h("th", {}, t))),
    ),
    h("tbody", {}, rows),
  );
}
