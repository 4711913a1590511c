// A patient's page: the record, the accepted θ and every session's result over sessions,
// every session with its result, the decision on it, its reports and exports; archiving the
// patient or a session, and choosing sessions to compare.

import * as api from "../api.js";
import { axis, COLORS, createChart, dataTable, safeBounds, uPlot } from "../charts.js";
import { REAL_PATIENT_TASKS, Verdict } from "../constants.js";
import { append, h, heading, replace } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime, parseTime, theta, widestRange } from "../format.js";
import { acceptedFrom } from "./decision.js";
import { prosthesisPanel, recordList } from "./patient-record.js";
import { patientSessions } from "./patient-sessions.js";
import { decisionWords, VERDICT } from "./session-outcome.js";

/** A button that downloads `report`; a failure is said in `problem`. */
function downloadMaker(problem) {
  return function downloadButton(label, report, { name = label } = {}) {
    const button = h(
      "button",
      { type: "button", class: "button secondary small", "aria-label": name === label ? null : name },
      label,
    );
    button.addEventListener("click", async () => {
      problem.hidden = true;
      button.disabled = true;
      try {
        await api.download(report);
      } catch (error) {
        if (error.status === 401) return;
        problem.textContent =
          error.status === 404
            ? `${name}: not available on this server yet.`
            : `${name}: ${describe(error, { thing: "report" })}`;
        problem.hidden = false;
      } finally {
        button.disabled = false;
      }
    });
    return button;
  };
}

/** Archive (or restore) the patient: its button, and where a refusal is said. */
function archiveControl(patient, app) {
  const archived = Boolean(patient.archived_at);
  const error = h("p", { class: "action-error", role: "alert", hidden: true });
  const button = h(
    "button",
    { type: "button", class: "button secondary" },
    archived ? "Restore patient" : "Archive patient",
  );
  button.addEventListener("click", async () => {
    button.disabled = true;
    error.hidden = true;
    try {
      await api.archivePatient(patient.id, archived ? "restore" : "archive");
      app.go(location.hash);
    } catch (failure) {
      if (failure.status === 401) return;
      error.textContent = describe(failure, { thing: "patient" });
      error.hidden = false;
      button.disabled = false;
    }
  });
  return { button, error };
}

function pageHead(patient, downloadButton, archive) {
  const archived = Boolean(patient.archived_at);
  const newSession = h(
    "a",
    { class: "button primary big", href: `#/patients/${patient.id}/sessions/new` },
    "New session",
  );
  return [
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
        archived ? null : newSession,
        h("a", { class: "button secondary", href: `#/patients/${patient.id}/edit` }, "Edit patient"),
        downloadButton("Patient report (PDF)", api.REPORTS.patientPdf(patient.id, patient.code)),
        patient.live_session ? null : archive.button,
      ),
    ),
    archived
      ? h(
          "p",
          { class: "notice archived-notice", role: "status" },
          `Archived ${dateTime(patient.archived_at)}: not in the patient list, every record kept. ` +
            "Restore the patient to start a new session.",
        )
      : null,
  ];
}

function currentTheta(patient) {
  return h(
    "section",
    { class: "panel current-theta", "aria-labelledby": "current-theta-title" },
    h("h2", { id: "current-theta-title" }, "Personalized θ"),
    h("p", { class: "personalized" }, theta(patient.personalized_theta)),
    h(
      "p",
      { class: "hint" },
      patient.personalized_theta === null
        ? "No accepted result yet: a new session starts from θ 1.0."
        : [acceptedFrom(patient), ". A new session starts here and confirms or refines it."],
    ),
  );
}

/** The results chart and the sessions table, built once and redrawn by `load` from the
 * server's list (archived sessions too when asked). */
function sessionsPart(patient, context) {
  const state = { chart: null, table: null };
  const results = h("section", { class: "panel" });
  const status = h("p", { class: "count", role: "status", "aria-live": "polite" });
  const showArchived = h("input", { type: "checkbox", id: "show-archived-sessions" });
  const panel = h(
    "section",
    { class: "panel", "aria-labelledby": "sessions-title" },
    h("h2", { id: "sessions-title" }, "Sessions"),
    h(
      "div",
      { class: "choice show-archived" },
      showArchived,
      h("label", { for: "show-archived-sessions" }, "Show archived sessions"),
    ),
    status,
  );
  async function load(words = "") {
    status.textContent = words;
    const sessions = await api.listSessions(patient.id, { archived: showArchived.checked });
    state.chart?.destroy();
    const ended = sessions.filter((s) => s.result !== null);
    const real = ended.filter((s) => REAL_PATIENT_TASKS.includes(s.task));
    state.chart = resultsChart(results, real, ended.length - real.length);
    state.table?.remove();
    state.table = sessions.length
      ? patientSessions([...sessions].sort((a, b) => b.id - a.id), { ...context, changed: load })
      : h("p", { class: "muted" }, "No sessions yet. Start one with “New session”.");
    panel.append(state.table);
  }
  showArchived.addEventListener("change", () =>
    load().catch((error) => {
      status.textContent = describe(error, { thing: "patient" });
    }),
  );
  return { elements: [results, panel], load, destroy: () => state.chart?.destroy() };
}

export async function render(view, [id], app) {
  const [patient, personalizers] = await Promise.all([
    api.getPatient(id),
    api.listPersonalizers(),
  ]);
  const methods = new Map(personalizers.map((p) => [p.name, p.label]));
  const downloadError = h("p", { class: "action-error", role: "alert", hidden: true });
  const downloadButton = downloadMaker(downloadError);
  const archive = archiveControl(patient, app);
  const sessions = sessionsPart(patient, { app, patient, downloadButton, methods });
  append(view, [
    pageHead(patient, downloadButton, archive),
    downloadError,
    archive.error,
    h(
      "div",
      { class: "patient-top" },
      h("section", { class: "panel", "aria-label": "Patient record" }, recordList(patient)),
      currentTheta(patient),
    ),
    prosthesisPanel(patient),
    sessions.elements,
  ]);
  await sessions.load();
  return sessions.destroy;
}

function resultsTable(ended) {
  const table = dataTable("Results over sessions", [
    ["Date", (s) => dateTime(s.ended_at ?? s.created_at)],
    ["Session", (s) => String(s.id)],
    ["Result θ", (s) => theta(s.result.theta)],
    ["Interval", (s) => `${theta(s.result.lower)} to ${theta(s.result.upper)}`],
    ["Verdict", (s) => VERDICT[s.result.verdict]?.[0] ?? s.result.verdict],
    ["Decision", (s) => decisionWords(s)],
  ]);
  table.update(ended);
  return table.element;
}

function resultsFigure() {
  return h(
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
}

/** A series of points only (no line), drawn as `points` says. */
function pointsOnly(label, stroke, points) {
  return { label, stroke, width: 0, paths: () => null, points: { show: true, size: 12, ...points } };
}

function resultsOptions(ended, low, high) {
  return {
    scales: {
      x: { time: false, range: (_u, min, max) => [min - 0.5, max + 0.5] },
      y: { range: [low - 0.1, high + 0.1] },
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
      pointsOnly("Converged", COLORS.primary, { fill: COLORS.primary }),
      pointsOnly("Not converged or not found", COLORS.secondary, { fill: "#fff", width: 3 }),
      pointsOnly("Rejected", "#8a949e", { fill: "#d5dade", width: 2 }),
    ],
    hooks: { draw: [safeBounds(low, high)] },
  };
}

/** [x, the θ accepted so far, converged, not converged or not found, rejected]. */
function resultsData(ended) {
  let accepted = null;
  const acceptedSoFar = ended.map((s) => {
    if (s.accepted && !s.revoked_at) accepted = s.personalized_theta;
    return accepted;
  });
  const converged = (s) => s.result.verdict === Verdict.converged;
  const where = (keep) => ended.map((s) => (keep(s) ? s.result.theta : null));
  return [
    ended.map((_s, i) => i + 1),
    acceptedSoFar,
    where((s) => s.accepted !== false && converged(s)),
    where((s) => s.accepted !== false && !converged(s)),
    where((s) => s.accepted === false),
  ];
}

/** The chart and table of each ended session's result with the patient, in `panel` (practice
 * sessions, simulated, are counted beside it, not plotted); the chart (or null). */
function resultsChart(panel, sessions, practice) {
  const ended = [...sessions].sort((a, b) => a.id - b.id);
  const apart = practice
    ? h(
        "p",
        { class: "muted" },
        practice === 1
          ? "1 practice (simulated) session is not plotted: its result is not the patient’s."
          : `${practice} practice (simulated) sessions are not plotted: their results are not ` +
            "the patient’s.",
      )
    : null;
  if (!ended.length) {
    const none = "The result of each ended session with the patient will be plotted here.";
    replace(panel, h("p", { class: "muted" }, none), apart);
    return null;
  }
  const [low, high] = widestRange(ended);
  const figure = resultsFigure();
  replace(panel, figure, resultsTable(ended), apart);
  const chart = createChart(figure, resultsOptions(ended, low, high), 200);
  chart.setData(resultsData(ended));
  return chart;
}

/** "12 Mar" (in full "12 Mar 2026, 14:05 · session 7") for a session on the chart. */
function sessionDay(session, full = false) {
  if (!session) return "";
  const when = session.ended_at ?? session.created_at;
  if (full) return `${dateTime(when)} · session ${session.id}`;
  return parseTime(when).toLocaleDateString(undefined, { day: "numeric", month: "short" });
}
