// A patient's page: the record, the accepted θ and every session's result over sessions,
// every session with its result, the decision on it, its reports and exports.

import * as api from "../api.js";
import { axis, COLORS, createChart, dataTable, safeBounds, uPlot } from "../charts.js";
import { h, heading } from "../dom.js";
import { describe } from "../errors.js";
import {
  dateTime,
  number,
  parseTime,
  SIDE_WORDS,
  stateWord,
  TASK_WORDS,
  THETA_MAX,
  THETA_MIN,
  theta,
} from "../format.js";
import { reachCount, VERDICT } from "./session-outcome.js";

export async function render(view, [id], app) {
  const [patient, sessions, personalizers] = await Promise.all([
    api.getPatient(id),
    api.listSessions(id),
    api.listPersonalizers(),
  ]);
  const methods = new Map(personalizers.map((p) => [p.name, p.label]));
  const newestFirst = [...sessions].sort((a, b) => b.id - a.id);
  const ended = sessions.filter((s) => s.result !== null).sort((a, b) => a.id - b.id);
  const downloadError = h("p", { class: "action-error", role: "alert", hidden: true });

  function downloadButton(label, report, { name = label } = {}) {
    const button = h(
      "button",
      {
        type: "button",
        class: "button secondary small",
        "aria-label": name === label ? null : name,
      },
      label,
    );
    button.addEventListener("click", async () => {
      downloadError.hidden = true;
      button.disabled = true;
      try {
        await api.download(report);
      } catch (error) {
        if (error.status === 401) return;
        downloadError.textContent =
          error.status === 404
            ? `${name}: not available on this server yet.`
            : `${name}: ${describe(error, { thing: "report" })}`;
        downloadError.hidden = false;
      } finally {
        button.disabled = false;
      }
    });
    return button;
  }

  const record = h(
    "dl",
    { class: "record" },
    item("Name", patient.display_name ?? "Not recorded"),
    item("Side", SIDE_WORDS[patient.side] ?? "Not recorded"),
    item("Upper arm", patient.upper_arm_cm ? `${number(patient.upper_arm_cm)} cm` : "Not recorded"),
    item("Forearm", patient.forearm_cm ? `${number(patient.forearm_cm)} cm` : "Not recorded"),
    item("Added", dateTime(patient.created_at)),
    patient.notes ? item("Notes", patient.notes, "notes") : null,
  );

  const resultsTable = dataTable("Results over sessions", [
    ["Date", (s) => dateTime(s.ended_at ?? s.created_at)],
    ["Session", (s) => String(s.id)],
    ["Result θ", (s) => theta(s.result.theta)],
    ["Interval", (s) => `${theta(s.result.lower)} to ${theta(s.result.upper)}`],
    ["Verdict", (s) => VERDICT[s.result.verdict]?.[0] ?? s.result.verdict],
    ["Decision", (s) => DECISION_WORDS[s.accepted]],
  ]);
  resultsTable.update(ended);
  const chartFigure = h(
    "figure",
    {
      class: "chart",
      dataset: { chart: "personalized" },
      "aria-label": "Each session's result and the accepted θ",
    },
    h(
      "figcaption",
      {},
      h("span", { class: "chart-title" }, "Results over sessions"),
      h(
        "span",
        { class: "hint" },
        " line: accepted θ · filled: converged · open: not converged or not found · grey: rejected",
      ),
    ),
    h("div", { class: "chart-body" }),
  );

  view.append(
    h(
      "nav",
      { class: "crumbs", "aria-label": "Breadcrumb" },
      h("a", { href: "#/patients" }, "Patients"),
      ` › ${patient.code}`,
    ),
    h(
      "div",
      { class: "view-head" },
      heading(`Patient ${patient.code}`),
      h(
        "div",
        { class: "actions" },
        h(
          "a",
          { class: "button primary big", href: `#/patients/${patient.id}/sessions/new` },
          "New session",
        ),
        h(
          "a",
          { class: "button secondary", href: `#/patients/${patient.id}/edit` },
          "Edit patient",
        ),
        downloadButton("Patient report (PDF)", api.REPORTS.patientPdf(patient.id, patient.code)),
      ),
    ),
    downloadError,
    h(
      "div",
      { class: "patient-top" },
      h("section", { class: "panel", "aria-label": "Patient record" }, record),
      h(
        "section",
        { class: "panel current-theta", "aria-labelledby": "current-theta-title" },
        h("h2", { id: "current-theta-title" }, "Personalized θ"),
        h("p", { class: "personalized" }, theta(patient.personalized_theta)),
        h(
          "p",
          { class: "hint" },
          patient.personalized_theta === null
            ? "No accepted result yet: a new session starts from θ 1.0."
            : `Accepted from session ${patient.personalized_session_id}; a new session starts ` +
                "here and confirms or refines it.",
        ),
      ),
    ),
    h(
      "section",
      { class: "panel" },
      ended.length
        ? [chartFigure, resultsTable.element]
        : h("p", { class: "muted" }, "The result of each ended session will be plotted here."),
    ),
    h(
      "section",
      { class: "panel", "aria-labelledby": "sessions-title" },
      h("h2", { id: "sessions-title" }, "Sessions"),
      sessions.length
        ? sessionsTable(newestFirst, app, downloadButton, methods)
        : h("p", { class: "muted" }, "No sessions yet. Start one with “New session”."),
    ),
  );

  if (!ended.length) return null;
  const chart = createChart(
    chartFigure,
    {
      scales: {
        x: { time: false, range: (_u, min, max) => [min - 0.5, max + 0.5] },
        y: { range: [THETA_MIN - 0.1, THETA_MAX + 0.1] },
      },
      axes: [
        axis("Session, by date", {
          splits: (u) => u.data[0],
          values: (_u, splits) => splits.map((i) => sessionDay(ended[i - 1])),
        }),
        axis("θ"),
      ],
      // The legend's marks as the points are drawn (filled, open, grey), not uPlot's squares.
      legend: {
        markers: {
          fill: (_u, i) => [null, "transparent", COLORS.primary, "#fff", "#d5dade"][i],
          stroke: (_u, i) => [null, COLORS.primary, COLORS.primary, COLORS.secondary, "#8a949e"][i],
          width: 3,
        },
      },
      series: [
        { label: "Session", value: (_u, i) => (i ? sessionDay(ended[i - 1], true) : "—") },
        {
          label: "Accepted θ",
          stroke: COLORS.primary,
          width: 2,
          paths: uPlot.paths.stepped({ align: 1 }),
          points: { show: false },
        },
        {
          label: "Converged",
          stroke: COLORS.primary,
          width: 0,
          paths: () => null,
          points: { show: true, size: 12, fill: COLORS.primary },
        },
        {
          label: "Not converged or not found",
          stroke: COLORS.secondary,
          width: 0,
          paths: () => null,
          points: { show: true, size: 12, fill: "#fff", width: 3 },
        },
        {
          label: "Rejected",
          stroke: "#8a949e",
          width: 0,
          paths: () => null,
          points: { show: true, size: 12, fill: "#d5dade", width: 2 },
        },
      ],
      hooks: { draw: [safeBounds(THETA_MIN, THETA_MAX)] },
    },
    200,
  );
  let accepted = null;
  const acceptedSoFar = ended.map((s) => {
    if (s.accepted) accepted = s.personalized_theta;
    return accepted;
  });
  const shown = (s, keep) => (keep(s) ? s.result.theta : null);
  chart.setData([
    ended.map((_s, i) => i + 1),
    acceptedSoFar,
    ended.map((s) => shown(s, (x) => x.accepted !== false && x.result.verdict === "converged")),
    ended.map((s) => shown(s, (x) => x.accepted !== false && x.result.verdict !== "converged")),
    ended.map((s) => shown(s, (x) => x.accepted === false)),
  ]);
  return () => chart.destroy();
}

const DECISION_WORDS = {
  true: "accepted",
  false: "rejected",
  null: "awaiting a decision",
};

/** "12 Mar" (in full "12 Mar 2026, 14:05 · session 7") for a session on the chart. */
function sessionDay(session, full = false) {
  if (!session) return "";
  const when = session.ended_at ?? session.created_at;
  if (full) return `${dateTime(when)} · session ${session.id}`;
  return parseTime(when).toLocaleDateString(undefined, { day: "numeric", month: "short" });
}

function item(label, value, cls) {
  return h("div", { class: cls }, h("dt", {}, label), h("dd", {}, value));
}

function sessionsTable(sessions, app, downloadButton, methods) {
  return h(
    "div",
    { class: "table-wrap" },
    h(
      "table",
      { class: "table sessions" },
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          [
            "Session",
            "Date",
            "Clinician",
            "Task",
            "Reaches",
            "State",
            "Result",
            "Reports",
          ].map((label) => h("th", { scope: "col", class: label === "Result" ? "num" : null }, label)),
        ),
      ),
      h(
        "tbody",
        {},
        sessions.map((s) => {
          return h(
            "tr",
            { dataset: { session: String(s.id) } },
            h(
              "th",
              { scope: "row", class: "nowrap" },
              h("a", { href: `#/sessions/${s.id}` }, `Session ${s.id}`),
            ),
            h("td", { class: "nowrap" }, dateTime(s.created_at)),
            h(
              "td",
              {},
              s.clinician_id === app.clinician?.id ? "You" : `Clinician #${s.clinician_id}`,
            ),
            h(
              "td",
              {},
              TASK_WORDS[s.task] ?? s.task,
              h("br"),
              h("span", { class: "hint" }, methods.get(s.personalizer) ?? s.personalizer),
            ),
            h(
              "td",
              {},
              s.result ? reachCount(s.result) : `${Math.max(0, s.iteration - 1)} of ${s.iterations}`,
            ),
            h(
              "td",
              {},
              h("span", { class: "state-chip", dataset: { state: s.state } }, stateWord(s.state)),
            ),
            h(
              "td",
              { class: "num" },
              s.result === null
                ? "—"
                : [
                    h("span", { class: "theta" }, theta(s.result.theta)),
                    h("br"),
                    h(
                      "span",
                      { class: `verdict-chip ${s.result.verdict}` },
                      VERDICT[s.result.verdict][0],
                    ),
                    h("br"),
                    h(
                      "span",
                      { class: "hint decision" },
                      s.state === "finished" ? DECISION_WORDS[String(s.accepted)] : "stopped early",
                    ),
                  ],
            ),
            h(
              "td",
              { class: "downloads" },
              downloadButton("PDF", api.REPORTS.sessionPdf(s.id), {
                name: `Session ${s.id} report (PDF)`,
              }),
              downloadButton("CSV", api.REPORTS.sessionCsv(s.id), {
                name: `Session ${s.id} export (CSV)`,
              }),
              downloadButton("JSON", api.REPORTS.sessionJson(s.id), {
                name: `Session ${s.id} export (JSON)`,
              }),
            ),
          );
        }),
      ),
    ),
  );
}
