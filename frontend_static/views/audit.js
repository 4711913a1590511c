// The audit log (admins only): who did what, to which patient or session, and when; filtered
// by who, what, patient and a time span, newest first.
//
// The filters and the table are built once; each change of a filter asks api.js for the
// entries again and replaces the rows, unless a newer request has been made since.

import * as api from "../api.js";
import { AuditAction } from "../constants.js";
import { h, heading, replace, table } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime, PAUSE_WORDS } from "../format.js";
import { field, input, select } from "../forms.js";
import { VERDICT_NAMES } from "./decision.js";
import { END_WORDS } from "./session-outcome.js";

/** Every action the service writes (`AuditAction`), in a clinician's words. */
const ACTIONS = {
  [AuditAction.sign_in]: "Signed in",
  [AuditAction.create_patient]: "Added a patient",
  [AuditAction.update_patient]: "Changed a patient",
  [AuditAction.create_session]: "Created a session",
  [AuditAction.import_session]: "Imported a session",
  [AuditAction.start]: "Started a session",
  [AuditAction.pause]: "Paused a session",
  [AuditAction.resume]: "Resumed a session",
  [AuditAction.stop]: "Stopped a session",
  [AuditAction.hold]: "Held θ",
  [AuditAction.release]: "Released θ",
  [AuditAction.finish]: "A session finished",
  [AuditAction.accept]: "Accepted a result (signed)",
  [AuditAction.reject]: "Rejected a result (signed)",
  [AuditAction.revoke]: "Revoked an acceptance (signed)",
  [AuditAction.configure]: "Sent θ to a prosthesis",
  [AuditAction.configured]: "A prosthesis acknowledged θ",
  [AuditAction.sign_out]: "Signed out",
  [AuditAction.note]: "Added a note",
  [AuditAction.device_token]: "Issued a device token",
  [AuditAction.export]: "Exported or printed",
  [AuditAction.create_clinic]: "Created a clinic",
  [AuditAction.create_clinician]: "Added a clinician",
  [AuditAction.update_clinician]: "Changed a clinician",
  [AuditAction.reset_password]: "Set a new password",
  [AuditAction.archive_patient]: "Archived a patient",
  [AuditAction.restore_patient]: "Restored a patient",
  [AuditAction.archive_session]: "Archived a session",
  [AuditAction.restore_session]: "Restored a session",
};

/** How an entry's detail reads: [its label, the words of its coded values]; a switch that
 * is on reads as its label alone, one that is off not at all. Other fields read by name. */
const DETAIL_WORDS = {
  theta: ["θ"],
  recommended: ["recommended θ"],
  verdict: ["verdict", VERDICT_NAMES],
  end_reason: ["ended:", END_WORDS],
  reason: ["why:", PAUSE_WORDS],
  override: ["an override"],
  format: ["as", { pdf: "PDF", csv: "CSV", json: "JSON", fhir: "FHIR", "replay.html": "replay" }],
  of: ["of the"],
  trajectories: ["with the arm's trajectories"],
  first: ["the first admin"],
};

/** An entry's detail as readable fields ("θ 1.750 · verdict not converged"), numbers at
 * θ's precision. */
function detailWords(detail) {
  if (!detail) return "";
  const value = (v) =>
    typeof v === "number" && !Number.isInteger(v)
      ? v.toFixed(3)
      : Array.isArray(v)
        ? v.join(", ")
        : String(v);
  return Object.entries(detail)
    .filter(([, v]) => v !== false)
    .map(([key, v]) => {
      const [label, words = {}] = DETAIL_WORDS[key] ?? [key.replaceAll("_", " ")];
      if (v === true) return label;
      return `${label} ${v === null ? "—" : (words[v] ?? value(v))}`;
    })
    .join(" · ");
}

/** A name from `names` by id, or "#id" for one that is gone. */
function named(names, id) {
  return names.get(id) ?? `#${id}`;
}

const COLUMNS = ["When", "Who", "What", "Patient", "Session", "Detail"];

/** A date field as the start of that day in this browser's zone, as ISO (UTC). */
function dayStart(control, plusDays = 0) {
  if (!control.value) return "";
  const day = new Date(`${control.value}T00:00:00`);
  day.setDate(day.getDate() + plusDays);
  return day.toISOString();
}

/** The five filters, their choices from the clinic's clinicians and patients. */
function filterControls(clinicians, patients) {
  return {
    who: select([["", "Anyone"], ...clinicians.map((c) => [String(c.id), c.display_name])], ""),
    what: select([["", "Anything"], ...Object.entries(ACTIONS)], ""),
    patient: select([["", "Any patient"], ...patients.map((p) => [String(p.id), p.code])], ""),
    since: input({ type: "date" }),
    until: input({ type: "date" }),
  };
}

/** The filters as GET /api/audit's query (the "to" day included). */
function query(filters) {
  return {
    clinician_id: filters.who.value,
    action: filters.what.value,
    patient_id: filters.patient.value,
    since: dayStart(filters.since),
    until: dayStart(filters.until, 1),
  };
}

function entryRow(e, { names, codes }) {
  return h(
    "tr",
    {},
    h("td", { class: "nowrap" }, dateTime(e.at)),
    h("td", {}, e.clinician_id === null ? "The system" : named(names, e.clinician_id)),
    h("td", {}, ACTIONS[e.action] ?? e.action),
    h("td", {}, e.patient_id === null ? "—" : named(codes, e.patient_id)),
    h(
      "td",
      {},
      e.session_id === null
        ? "—"
        : h("a", { href: `#/sessions/${e.session_id}` }, `Session ${e.session_id}`),
    ),
    h("td", { class: "small" }, detailWords(e.detail)),
  );
}

/** The entries the filters ask for, in the table; an older answer that arrives after a newer
 * request is not shown (`state.asked` counts the requests). */
async function show(state, page) {
  page.problem.hidden = true;
  const mine = ++state.asked;
  try {
    const entries = await api.auditLog(query(page.filters));
    if (mine !== state.asked) return;
    replace(page.body, entries.map((e) => entryRow(e, state)));
    page.count.textContent =
      entries.length === 1 ? "1 entry" : `${entries.length} entries (newest first, at most 200)`;
  } catch (error) {
    if (error.status === 401 || mine !== state.asked) return;
    page.problem.textContent = describe(error);
    page.problem.hidden = false;
  }
}

function filterPanel(filters) {
  return h(
    "section",
    { class: "panel form audit-filters", "aria-label": "Filters" },
    h(
      "div",
      { class: "row" },
      field({ name: "who", label: "Who", control: filters.who }),
      field({ name: "what", label: "What", control: filters.what }),
      field({ name: "patient", label: "Patient", control: filters.patient }),
      field({ name: "since", label: "From (day)", control: filters.since }),
      field({ name: "until", label: "To (day, included)", control: filters.until }),
    ),
  );
}

export async function render(view) {
  const [clinicians, patients] = await Promise.all([
    api.listClinicians(),
    api.listPatients({ archived: true }),
  ]);
  const state = {
    names: new Map(clinicians.map((c) => [c.id, c.display_name])),
    codes: new Map(patients.map((p) => [p.id, p.code])),
    asked: 0,
  };
  const page = {
    filters: filterControls(clinicians, patients),
    body: h("tbody"),
    count: h("p", { class: "count", role: "status", "aria-live": "polite" }),
    problem: h("p", { class: "action-error", role: "alert", hidden: true }),
  };
  for (const control of Object.values(page.filters)) {
    control.addEventListener("change", () => show(state, page));
  }
  view.append(
    h("div", { class: "view-head" }, heading("Audit log")),
    filterPanel(page.filters),
    h(
      "section",
      { class: "panel" },
      page.count,
      page.problem,
      h("div", { class: "table-wrap" }, table("audit", "Audit log", COLUMNS, page.body)),
    ),
  );
  await show(state, page);
}
