// The audit log (admins only): who did what, to which patient or session, and when; filtered
// by who, what, patient and a time span, newest first.

import * as api from "../api.js";
import { h, heading, replace } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime } from "../format.js";
import { field, input, select } from "../forms.js";

/** The actions the service writes, in a clinician's words. */
const ACTIONS = {
  "sign-in": "Signed in",
  "create-patient": "Added a patient",
  "update-patient": "Changed a patient",
  "create-session": "Created a session",
  "import-session": "Imported a session",
  start: "Started a session",
  pause: "Paused a session",
  resume: "Resumed a session",
  stop: "Stopped a session",
  hold: "Held θ",
  release: "Released θ",
  finish: "A session finished",
  accept: "Accepted a result (signed)",
  reject: "Rejected a result (signed)",
  revoke: "Revoked an acceptance (signed)",
  configure: "Sent θ to a prosthesis",
  configured: "A prosthesis acknowledged θ",
  "sign-out": "Signed out",
  note: "Added a note",
  "device-token": "Issued a device token",
  export: "Exported or printed",
  "create-clinic": "Created a clinic",
  "create-clinician": "Added a clinician",
  "update-clinician": "Changed a clinician",
  "reset-password": "Set a new password",
  "archive-patient": "Archived a patient",
  "restore-patient": "Restored a patient",
  "archive-session": "Archived a session",
  "restore-session": "Restored a session",
};

/** An entry's detail as readable fields ("theta 1.750 · verdict not-converged"), numbers
 * at θ's precision. */
function detailWords(detail) {
  if (!detail) return "";
  const value = (v) =>
    typeof v === "number" && !Number.isInteger(v)
      ? v.toFixed(3)
      : Array.isArray(v)
        ? v.join(", ")
        : String(v);
  return Object.entries(detail)
    .map(([key, v]) => `${key.replaceAll("_", " ")} ${v === null ? "—" : value(v)}`)
    .join(" · ");
}

/** A name from `names` by id, or "#id" for one that is gone. */
function named(names, id) {
  return names.get(id) ?? `#${id}`;
}

export async function render(view) {
  const [clinicians, patients] = await Promise.all([api.listClinicians(), api.listPatients({ archived: true })]);
  const names = new Map(clinicians.map((c) => [c.id, c.display_name]));
  const codes = new Map(patients.map((p) => [p.id, p.code]));
  const who = select(
    [["", "Anyone"], ...clinicians.map((c) => [String(c.id), c.display_name])],
    "",
  );
  const what = select([["", "Anything"], ...Object.entries(ACTIONS)], "");
  const patient = select([["", "Any patient"], ...patients.map((p) => [String(p.id), p.code])], "");
  const since = input({ type: "date" });
  const until = input({ type: "date" });
  const body = h("tbody");
  const count = h("p", { class: "count", role: "status", "aria-live": "polite" });
  const problem = h("p", { class: "action-error", role: "alert", hidden: true });

  /** A date field as the start of that day in this browser's zone, as ISO (UTC). */
  const dayStart = (control, plusDays = 0) => {
    if (!control.value) return "";
    const day = new Date(`${control.value}T00:00:00`);
    day.setDate(day.getDate() + plusDays);
    return day.toISOString();
  };

  let asked = 0; // the newest request: an older answer arriving after it is not shown
  async function show() {
    problem.hidden = true;
    const mine = ++asked;
    try {
      const entries = await api.auditLog({
        clinician_id: who.value,
        action: what.value,
        patient_id: patient.value,
        since: dayStart(since),
        until: dayStart(until, 1),
      });
      if (mine !== asked) return;
      replace(
        body,
        entries.map((e) =>
          h(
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
          ),
        ),
      );
      count.textContent =
        entries.length === 1 ? "1 entry" : `${entries.length} entries (newest first, at most 200)`;
    } catch (error) {
      if (error.status === 401 || mine !== asked) return;
      problem.textContent = describe(error);
      problem.hidden = false;
    }
  }
  for (const control of [who, what, patient, since, until]) {
    control.addEventListener("change", show);
  }

  view.append(
    h("div", { class: "view-head" }, heading("Audit log")),
    h(
      "section",
      { class: "panel form audit-filters", "aria-label": "Filters" },
      h(
        "div",
        { class: "row" },
        field({ name: "who", label: "Who", control: who }),
        field({ name: "what", label: "What", control: what }),
        field({ name: "patient", label: "Patient", control: patient }),
        field({ name: "since", label: "From (day)", control: since }),
        field({ name: "until", label: "To (day, included)", control: until }),
      ),
    ),
    h(
      "section",
      { class: "panel" },
      count,
      problem,
      h(
        "div",
        { class: "table-wrap" },
        h(
          "table",
          { class: "table audit" },
          h("caption", { class: "visually-hidden" }, "Audit log"),
          h(
            "thead",
            {},
            h(
              "tr",
              {},
              ["When", "Who", "What", "Patient", "Session", "Detail"].map((label) =>
                h("th", { scope: "col" }, label),
              ),
            ),
          ),
          body,
        ),
      ),
    ),
  );
  await show();
}
