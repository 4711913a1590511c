// The patient page's sessions table: each session with its result, the decision on it, its
// reports, archiving it, and a tick box to choose it for the comparison.

import * as api from "../api.js";
import { LIVE_STATES, TaskKind } from "../constants.js";
import { h } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime, stateWord, TASK_WORDS, theta } from "../format.js";
import { LINES } from "./compare.js";
import { reachCount, verdictAndDecision } from "./session-outcome.js";

const LIVE = new Set(LIVE_STATES);
/** [header, the class its cells share]: `pick` and `downloads` are for the screen only. */
const COLUMNS = [
  ["Compare", "pick"],
  ["Session", null],
  ["Date", null],
  ["Clinician", null],
  ["Task", null],
  ["Reaches", null],
  ["State", null],
  ["Result", "num"],
  ["Files", "downloads"],
];

/** The comparison's button and hint, from the sessions ticked (`chosen`). */
function compareBar(app, patient, chosen) {
  const button = h(
    "button",
    { type: "button", class: "button primary", disabled: true },
    "Compare the chosen sessions",
  );
  const hint = h("p", { class: "hint", id: "compare-hint" }, "");
  button.setAttribute("aria-describedby", "compare-hint");
  button.addEventListener("click", () => {
    const ids = [...chosen].sort((a, b) => a - b).join(",");
    app.go(`#/patients/${patient.id}/compare/${ids}`);
  });
  function show() {
    button.disabled = chosen.size < 2 || chosen.size > LINES.length;
    hint.textContent =
      chosen.size < 2
        ? "Tick two or more sessions to see them side by side."
        : chosen.size > LINES.length
          ? `At most ${LINES.length} at a time: untick ${chosen.size - LINES.length}.`
          : `${chosen.size} sessions chosen.`;
  }
  show();
  return { element: h("div", { class: "compare-bar" }, button, hint), show };
}

/** Archive (or restore) session `s`; a refusal is said in `problem`, a success reloads. */
function archiveButton(s, problem, changed) {
  if (LIVE.has(s.state)) return h("span", { class: "hint" }, "stop it to archive");
  const action = s.archived_at ? "restore" : "archive";
  const label = s.archived_at ? "Restore" : "Archive";
  const button = h(
    "button",
    { type: "button", class: "button secondary small", "aria-label": `${label} session ${s.id}` },
    label,
  );
  button.addEventListener("click", async () => {
    button.disabled = true;
    problem.hidden = true;
    try {
      await api.changeSession(s.id, action);
      await changed(
        s.archived_at
          ? `Session ${s.id} is restored.`
          : `Session ${s.id} is archived: every record is kept; “Show archived sessions” shows it.`,
      );
    } catch (error) {
      if (error.status === 401) return;
      problem.textContent = `Session ${s.id}: ${describe(error, { thing: "session", action })}`;
      problem.hidden = false;
      button.disabled = false;
    }
  });
  return button;
}

function pick(s, chosen, changed) {
  const box = h("input", {
    type: "checkbox",
    "aria-label": `Compare session ${s.id}`,
    onchange: () => {
      if (box.checked) chosen.add(s.id);
      else chosen.delete(s.id);
      changed();
    },
  });
  return box;
}

function downloads(s, downloadButton) {
  return [
    downloadButton("PDF", api.REPORTS.sessionPdf(s.id), { name: `Session ${s.id} report (PDF)` }),
    downloadButton("CSV", api.REPORTS.sessionCsv(s.id), { name: `Session ${s.id} export (CSV)` }),
    downloadButton("JSON", api.REPORTS.sessionJson(s.id), {
      name: `Session ${s.id} export (JSON)`,
    }),
    s.task === TaskKind.simulated
      ? null
      : downloadButton("JSON + arm", api.REPORTS.sessionJsonWithTrajectories(s.id), {
          name: `Session ${s.id} export with the arm's trajectories (JSON)`,
        }),
  ];
}

/** One session's row; `row` holds what its cells need. */
function sessionRow(s, row) {
  const reaches = s.result
    ? reachCount(s.result)
    : `${Math.max(0, s.iteration - 1)} of ${s.iterations}`;
  const result =
    s.result === null
      ? "—"
      : [h("span", { class: "theta" }, theta(s.result.theta)), h("br"), verdictAndDecision(s)];
  return h(
    "tr",
    { dataset: { session: String(s.id) }, class: s.archived_at ? "archived" : null },
    h("td", { class: "pick" }, pick(s, row.chosen, row.choiceChanged)),
    h(
      "th",
      { scope: "row", class: "nowrap" },
      h("a", { href: `#/sessions/${s.id}` }, `Session ${s.id}`),
      s.archived_at ? [h("br"), h("span", { class: "archived-chip" }, "Archived")] : null,
    ),
    h("td", { class: "when" }, dateTime(s.created_at)),
    h("td", {}, s.clinician_id === row.app.clinician?.id ? "You" : `Clinician #${s.clinician_id}`),
    h(
      "td",
      {},
      TASK_WORDS[s.task] ?? s.task,
      h("br"),
      h("span", { class: "hint" }, row.methods.get(s.personalizer) ?? s.personalizer),
    ),
    h("td", {}, reaches),
    h("td", {}, h("span", { class: "state-chip", dataset: { state: s.state } }, stateWord(s.state))),
    h("td", { class: "num" }, result),
    h(
      "td",
      { class: "downloads" },
      downloads(s, row.downloadButton),
      h("br"),
      archiveButton(s, row.problem, row.changed),
    ),
  );
}

/** The table, and under it the comparison's button; `changed(words)` reloads after an
 * archive or a restore, saying what happened. */
export function patientSessions(sessions, { app, patient, downloadButton, methods, changed }) {
  const chosen = new Set();
  const problem = h("p", { class: "action-error", role: "alert", hidden: true });
  const bar = compareBar(app, patient, chosen);
  const row = { app, methods, downloadButton, problem, changed, chosen, choiceChanged: bar.show };
  const table = h(
    "table",
    { class: "table sessions" },
    h(
      "thead",
      {},
      h("tr", {}, COLUMNS.map(([label, kind]) => h("th", { scope: "col", class: kind }, label))),
    ),
    h(
      "tbody",
      {},
      sessions.map((s) => sessionRow(s, row)),
    ),
  );
  return h(
    "div",
    { class: "patient-sessions" },
    problem,
    h("div", { class: "table-wrap" }, table),
    bar.element,
  );
}
