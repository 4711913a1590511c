// The live session: its state in big letters, reach n of N, the controls (holding θ too), the
// 3D view, the live charts, the clinicians' notes, and the result with its verdict for the
// clinician to accept or reject when it ends.

import * as api from "../api.js";
import { append, h, heading, patientCrumbs, replace } from "../dom.js";
import { describe } from "../errors.js";
import { ENDED_STATES, SessionState, TaskKind } from "../constants.js";
import {
  dateTime,
  MODE_WORDS,
  number,
  PAUSE_WORDS,
  stateWord,
  TASK_WORDS,
  theta,
} from "../format.js";
import { SessionStream } from "../live.js";
import { devicePanel, takeDeviceToken } from "./device.js";
import { sessionCharts } from "./session-charts.js";
import { holdPanel } from "./hold.js";
import { notesPanel } from "./notes.js";
import { showOutcome, stopDialog } from "./session-outcome.js";
import { view3dPanel } from "./view3d.js";

const ENDED = new Set(ENDED_STATES);

/** What the method is doing: "Ended" once the session ended, "Held" while a clinician holds
 * θ (the method then only learns), else its mode at the last reach. */
function modeWords(session, last) {
  if (ENDED.has(session.state)) return "Ended";
  if (session.held_theta !== null) return "Held";
  return last?.mode ? MODE_WORDS[last.mode] : "—";
}
const ACTIONS = {
  created: ["start", "stop"],
  running: ["pause", "stop"],
  paused: ["resume", "stop"],
};
const ACTION_LABELS = { start: "Start", pause: "Pause", resume: "Resume", stop: "Stop…" };
const STREAM_WORDS = {
  connecting: "Connecting to the live data…",
  live: "Live data",
  reconnecting: "Connection lost: reconnecting…",
  ended: "Session ended",
};

/** [status, words] of a connected session's device, from the session's state, whether the
 * device is connected now, and how many reaches it has sent (a device that sent some and is
 * gone was lost; one that never connected was not seen yet). */
export function deviceStatus(state, connected, reaches) {
  if (connected && state === SessionState.created) return ["ready", "Device ready: press Start"];
  if (connected && state === SessionState.paused) return ["ready", "Device ready: press Resume"];
  if (connected) return ["running", "Device connected: reaches arriving"];
  if (reaches > 0 || state === SessionState.running) {
    return reaches > 0
      ? ["lost", "Device lost: waiting for it to reconnect…"]
      : ["not-seen", "Device not connected yet: the session waits for it"];
  }
  return ["not-seen", "Device not connected yet: set it up below"];
}

export async function render(view, [id], app) {
  const sessionId = Number(id);
  let session = await api.getSession(sessionId);
  const [patient, personalizers] = await Promise.all([
    api.getPatient(session.patient_id),
    api.listPersonalizers(),
  ]);
  const method = personalizers.find((p) => p.name === session.personalizer);
  let iterations = [];
  let busy = false;

  // --- the parts of the page ----------------------------------------------------------------
  const stateBadge = h("p", { class: "state-badge", role: "status", "aria-live": "polite" });
  const device = h("p", { class: "device-indicator", role: "status", "aria-live": "polite" });
  const stream = h("p", { class: "stream-status", role: "status", "aria-live": "polite" });
  const progressText = h("p", { class: "progress-text" });
  const progressBar = h("progress", {
    max: String(session.iterations),
    value: "0",
    "aria-label": "Reaches done",
  });
  const progressNote = h("p", { class: "hint progress-note" });
  const controls = h("div", { class: "controls", role: "group", "aria-label": "Session controls" });
  const actionError = h("p", { class: "action-error", role: "alert", hidden: true });
  const result = h("section", { class: "result", hidden: true, "aria-live": "polite" });
  const hold = holdPanel(sessionId, (next) => setSession(next));
  const numbers = {
    theta: h("dd", { class: "big-number" }),
    thetaHat: h("dd", { class: "big-number" }),
    score: h("dd", { class: "big-number" }),
    mode: h("dd", { class: "big-number mode" }),
  };
  const chartsRoot = h("div", { class: "charts" });
  const charts = sessionCharts(chartsRoot, session);
  const dialog = stopDialog(() => act("stop"));
  const deviceSetup =
    session.task === TaskKind.connected ? devicePanel(sessionId, takeDeviceToken(sessionId)) : null;

  append(view, [
    patientCrumbs(patient, `Session ${session.id}`),
    h(
      "div",
      { class: "live-head" },
      h(
        "div",
        {},
        heading(`${patient.code} · session ${session.id}`),
        h(
          "p",
          { class: "subtitle" },
          `${TASK_WORDS[session.task]} · ${method?.label ?? session.personalizer} · started at θ ${theta(session.start_theta)} · safe θ ${session.theta_min}–${session.theta_max} · created ${dateTime(session.created_at)}`,
        ),
        session.limits_that_bind.length
          ? h("p", { class: "subtitle" }, `This session's limits apply: ${session.limits_that_bind.join("; ")}.`)
          : null,
      ),
      h(
        "div",
        { class: "status-stack" },
        stateBadge,
        session.task === TaskKind.connected ? device : null,
        stream,
      ),
    ),
    h(
      "section",
      { class: "panel live-bar", "aria-label": "Progress and controls" },
      h("div", { class: "progress" }, progressText, progressBar, progressNote),
      controls,
      actionError,
      hold.element,
    ),
    result,
    deviceSetup,
    h(
      "dl",
      { class: "now" },
      h("div", {}, h("dt", {}, "θ for the next reach"), numbers.theta),
      h("div", {}, h("dt", {}, "Best θ so far"), numbers.thetaHat),
      h(
        "div",
        {},
        h("dt", {}, "Last score"),
        numbers.score,
        h("dd", { class: "hint" }, "Higher is better: closer and faster (0–200)."),
      ),
      h("div", {}, h("dt", {}, "The method is"), numbers.mode),
    ),
    view3dPanel(sessionId),
    chartsRoot,
    notesPanel(sessionId),
    dialog,
  ]);

  // --- showing the state --------------------------------------------------------------------
  function showState() {
    const state = session.state;
    stateBadge.textContent = stateWord(state);
    stateBadge.dataset.state = state;
    if (deviceSetup) {
      deviceSetup.hidden = ENDED.has(state);
      device.hidden = ENDED.has(state);
      const [status, words] = deviceStatus(state, session.device_connected, iterations.length);
      device.dataset.device = status;
      device.textContent = words;
    }
    const scored = iterations.filter((it) => !it.discarded).length;
    const discarded = iterations.length - scored;
    progressText.textContent = discarded
      ? `Scored reach ${scored} of ${session.iterations} · reach ${iterations.length} with ${discarded} repeated`
      : `Reach ${scored} of ${session.iterations}`;
    progressBar.value = scored;
    progressBar.setAttribute("aria-valuetext", `${scored} of ${session.iterations} reaches`);
    progressNote.textContent = [
      discarded
        ? `${scored} scored, ${discarded} repeated (failed reaches are repeated at the same θ).`
        : "",
      state === SessionState.paused && session.pause_reason
        ? `Paused: ${PAUSE_WORDS[session.pause_reason]}.`
        : "",
      session.archived_at
        ? "Archived: out of the patient’s session list (restore it from the patient’s page)."
        : "",
    ]
      .filter(Boolean)
      .join(" ");
    const last = iterations.at(-1);
    const lastScored = iterations.findLast((it) => !it.discarded);
    numbers.theta.textContent = ENDED.has(state) ? "—" : theta(session.theta);
    // Before its first scored reach a session has estimated nothing of this patient yet
    numbers.thetaHat.textContent = lastScored ? theta(session.theta_hat) : "—";
    numbers.score.textContent = lastScored ? number(lastScored.score) : "—";
    numbers.mode.textContent = modeWords(session, last);
    showControls(state);
    hold.show(session);
    showResult();
  }

  function showControls(state) {
    const actions = ACTIONS[state] ?? [];
    replace(
      controls,
      actions.map((action) =>
        h(
          "button",
          {
            type: "button",
            class: `button big ${action === "stop" ? "danger" : "primary"}`,
            dataset: { action },
            disabled: busy,
            onclick: () => (action === "stop" ? dialog.showModal() : act(action)),
          },
          ACTION_LABELS[action],
        ),
      ),
      ENDED.has(state)
        ? [
            h(
              "a",
              { class: "button big primary", href: `#/patients/${patient.id}/sessions/new` },
              "New session",
            ),
            h(
              "a",
              { class: "button big secondary", href: `#/patients/${patient.id}` },
              "Back to the patient",
            ),
          ]
        : null,
    );
  }

  function showResult() {
    result.hidden = !ENDED.has(session.state);
    if (!result.hidden) showOutcome(result, session, setSession);
  }

  let frame = null;
  function redraw() {
    if (frame) return;
    frame = requestAnimationFrame(() => {
      frame = null;
      showState();
      charts.update(iterations);
    });
  }

  function setSession(next) {
    session = next;
    redraw();
    if (ENDED.has(session.state)) {
      live.close();
      showStream("ended");
    }
  }

  function showStream(status, attempt = 0) {
    stream.dataset.stream = status;
    stream.textContent =
      STREAM_WORDS[status] +
      (status === "reconnecting" && attempt > 1 ? ` (attempt ${attempt})` : "");
  }

  // --- actions --------------------------------------------------------------------------
  async function act(action) {
    busy = true;
    actionError.hidden = true;
    showControls(session.state);
    try {
      session = await api.changeSession(sessionId, action);
    } catch (error) {
      if (error.status === 401) return;
      actionError.textContent = describe(error, { thing: "session", action });
      actionError.hidden = false;
      if (error.status === 409) session = await api.getSession(sessionId).catch(() => session);
    } finally {
      busy = false;
      setSession(session);
      const next = controls.querySelector("button.primary, a.primary");
      if (next && !document.querySelector("dialog[open]")) next.focus();
    }
  }

  // --- the stream -----------------------------------------------------------------------
  const live = new SessionStream(sessionId, {
    status: showStream,
    snapshot(next, fresh) {
      iterations = iterations.concat(fresh);
      setSession(next);
    },
    iteration(iteration, next) {
      iterations.push(iteration);
      setSession(next);
    },
    session: setSession,
    notFound() {
      showStream("ended");
      actionError.textContent = "This session no longer exists on the server.";
      actionError.hidden = false;
    },
  });
  showState();
  charts.update(iterations);
  live.start(0);

  return () => {
    live.close();
    if (frame) cancelAnimationFrame(frame);
    charts.destroy();
    if (dialog.open) dialog.close();
  };
}
