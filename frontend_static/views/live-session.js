// The live session: its state in big letters, reach n of N, the controls (holding θ too), the
// 3D view, the live charts, the clinicians' notes, and the result with its verdict for the
// clinician to accept or reject when it ends.
//
// The page is built once (`buildPage`); every change of the session or a new reach updates
// its text in place from one small state object (`show`), at most once a frame, so a box being
// typed in keeps its focus and its value.

import * as api from "../api.js";
import { ENDED_STATES, SessionState, TaskKind } from "../constants.js";
import { append, h, heading, patientCrumbs } from "../dom.js";
import { describe } from "../errors.js";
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
import { holdPanel } from "./hold.js";
import { notesPanel } from "./notes.js";
import { sessionCharts } from "./session-charts.js";
import { showOutcome, stopDialog } from "./session-outcome.js";
import { view3dPanel } from "./view3d.js";

const ENDED = new Set(ENDED_STATES);

/** The actions each state offers, in order. */
const ACTIONS = {
  [SessionState.created]: ["start", "stop"],
  [SessionState.running]: ["pause", "stop"],
  [SessionState.paused]: ["resume", "stop"],
};
const ACTION_LABELS = { start: "Start", pause: "Pause", resume: "Resume", stop: "Stop…" };
const STREAM_WORDS = {
  connecting: "Connecting to the live data…",
  live: "Live data",
  reconnecting: "Connection lost: reconnecting…",
  ended: "Session ended",
};

/** What the method is doing: "Ended" once the session ended, "Held" while a clinician holds
 * θ (the method then only learns), else its mode at the last reach. */
function modeWords(session, last) {
  if (ENDED.has(session.state)) return "Ended";
  if (session.held_theta !== null) return "Held";
  return last?.mode ? MODE_WORDS[last.mode] : "—";
}

/** [status, words] of a connected session's device, from the session's state, whether the
 * device is connected now, and how many reaches it has sent (a device that sent some and is
 * gone was lost; one that never connected was not seen yet). */
export function deviceStatus(state, connected, reaches) {
  if (connected && state === SessionState.created) return ["ready", "Device ready: press Start"];
  if (connected && state === SessionState.paused) return ["ready", "Device ready: press Resume"];
  if (connected) return ["running", "Device connected: reaches arriving"];
  if (reaches > 0) return ["lost", "Device lost: waiting for it to reconnect…"];
  if (state === SessionState.running) {
    return ["not-seen", "Device not connected yet: the session waits for it"];
  }
  return ["not-seen", "Device not connected yet: set it up below"];
}

/** The reach count in words: scored reach n of N, and every reach where some were repeated. */
function progressWords(state) {
  const { session, iterations } = state;
  const scored = iterations.filter((it) => !it.discarded).length;
  const repeated = iterations.length - scored;
  const notes = [
    repeated
      ? `${scored} scored, ${repeated} repeated (failed reaches are repeated at the same θ).`
      : "",
    session.state === SessionState.paused && session.pause_reason
      ? `Paused: ${PAUSE_WORDS[session.pause_reason]}.`
      : "",
    session.archived_at
      ? "Archived: out of the patient’s session list (restore it from the patient’s page)."
      : "",
  ];
  return {
    scored,
    text: repeated
      ? `Reach ${scored} of ${session.iterations} · ${repeated} repeated`
      : `Reach ${scored} of ${session.iterations}`,
    note: notes.filter(Boolean).join(" "),
  };
}

function statusLine(klass) {
  return h("p", { class: klass, role: "status", "aria-live": "polite" });
}

/** The controls, every one built once: an action's button, and the links shown at the end. */
function buildControls(patient, { act, askStop }) {
  const buttons = Object.fromEntries(
    Object.entries(ACTION_LABELS).map(([action, label]) => [
      action,
      h(
        "button",
        {
          type: "button",
          class: `button big ${action === "stop" ? "danger" : "primary"}`,
          dataset: { action },
          hidden: true,
          onclick: () => (action === "stop" ? askStop() : act(action)),
        },
        label,
      ),
    ]),
  );
  const after = [
    h(
      "a",
      { class: "button big primary", href: `#/patients/${patient.id}/sessions/new`, hidden: true },
      "New session",
    ),
    h(
      "a",
      { class: "button big secondary", href: `#/patients/${patient.id}`, hidden: true },
      "Back to the patient",
    ),
  ];
  const element = h(
    "div",
    { class: "controls", role: "group", "aria-label": "Session controls" },
    Object.values(buttons),
    after,
  );
  return { element, buttons, after };
}

function showControls(controls, { session, busy }) {
  const offered = ACTIONS[session.state] ?? [];
  for (const [action, button] of Object.entries(controls.buttons)) {
    button.hidden = !offered.includes(action);
    button.disabled = busy;
  }
  for (const link of controls.after) link.hidden = !ENDED.has(session.state);
}

function titleBlock(session, patient, method) {
  const limits = session.limits_that_bind;
  return h(
    "div",
    {},
    heading(`${patient.code} · session ${session.id}`),
    h(
      "p",
      { class: "subtitle" },
      `${TASK_WORDS[session.task]} · ${method?.label ?? session.personalizer} · started at θ ${theta(session.start_theta)} · safe θ ${session.theta_min}–${session.theta_max} · created ${dateTime(session.created_at)}`,
    ),
    limits.length
      ? h("p", { class: "subtitle" }, `This session's limits apply: ${limits.join("; ")}.`)
      : null,
  );
}

function nowNumbers(parts) {
  const item = (label, number, ...more) => h("div", {}, h("dt", {}, label), number, ...more);
  return h(
    "dl",
    { class: "now" },
    item("θ for the next reach", parts.theta),
    item("Best θ so far", parts.thetaHat),
    item(
      "Last score",
      parts.score,
      h("dd", { class: "hint" }, "Higher is better: closer and faster (0–200)."),
    ),
    item("The method is", parts.mode),
  );
}

/** Every part of the page, built once; `on` holds what its controls do. */
function buildPage(view, { session, patient, method }, on) {
  const connected = session.task === TaskKind.connected;
  const parts = {
    badge: statusLine("state-badge"),
    device: connected ? statusLine("device-indicator") : null,
    stream: statusLine("stream-status"),
    progressText: h("p", { class: "progress-text" }),
    progressBar: h("progress", {
      max: String(session.iterations),
      value: "0",
      "aria-label": "Reaches done",
    }),
    progressNote: h("p", { class: "hint progress-note" }),
    controls: buildControls(patient, on),
    actionError: h("p", { class: "action-error", role: "alert", hidden: true }),
    result: h("section", { class: "result", hidden: true, "aria-live": "polite" }),
    hold: holdPanel(session.id, on.changed),
    deviceSetup: connected ? devicePanel(session.id, takeDeviceToken(session.id)) : null,
    theta: h("dd", { class: "big-number" }),
    thetaHat: h("dd", { class: "big-number" }),
    score: h("dd", { class: "big-number" }),
    mode: h("dd", { class: "big-number mode" }),
    chartsRoot: h("div", { class: "charts" }),
    dialog: stopDialog(on.stop),
  };
  parts.charts = sessionCharts(parts.chartsRoot, session);
  append(view, [
    patientCrumbs(patient, `Session ${session.id}`),
    h(
      "div",
      { class: "live-head" },
      titleBlock(session, patient, method),
      h("div", { class: "status-stack" }, parts.badge, parts.device, parts.stream),
    ),
    h(
      "section",
      { class: "panel live-bar", "aria-label": "Progress and controls" },
      h("div", { class: "progress" }, parts.progressText, parts.progressBar, parts.progressNote),
      parts.controls.element,
      parts.actionError,
      parts.hold.element,
    ),
    parts.result,
    parts.deviceSetup,
    nowNumbers(parts),
    view3dPanel(session.id),
    parts.chartsRoot,
    notesPanel(session.id),
    parts.dialog,
  ]);
  return parts;
}

function showDevice(parts, { session, iterations }) {
  if (!parts.device) return;
  const ended = ENDED.has(session.state);
  parts.deviceSetup.hidden = ended;
  parts.device.hidden = ended;
  const [status, words] = deviceStatus(session.state, session.device_connected, iterations.length);
  parts.device.dataset.device = status;
  parts.device.textContent = words;
}

function showNumbers(parts, { session, iterations }) {
  const lastScored = iterations.findLast((it) => !it.discarded);
  parts.theta.textContent = ENDED.has(session.state) ? "—" : theta(session.theta);
  // Before its first scored reach a session has estimated nothing of this patient yet
  parts.thetaHat.textContent = lastScored ? theta(session.theta_hat) : "—";
  parts.score.textContent = lastScored ? number(lastScored.score) : "—";
  parts.mode.textContent = modeWords(session, iterations.at(-1));
}

/** The page from `state` ({session, iterations, busy}): text and visibility, in place. */
function show(parts, state, changed) {
  const { session } = state;
  parts.badge.textContent = stateWord(session.state);
  parts.badge.dataset.state = session.state;
  showDevice(parts, state);
  const progress = progressWords(state);
  parts.progressText.textContent = progress.text;
  parts.progressBar.value = progress.scored;
  parts.progressBar.setAttribute(
    "aria-valuetext",
    `${progress.scored} of ${session.iterations} reaches`,
  );
  parts.progressNote.textContent = progress.note;
  showNumbers(parts, state);
  showControls(parts.controls, state);
  parts.hold.show(session);
  // the outcome changes only with the session (a decision, a revocation), never with a reach
  parts.result.hidden = !ENDED.has(session.state);
  if (!parts.result.hidden) showOutcome(parts.result, session, changed);
}

function showStream(stream, status, attempt = 0) {
  stream.dataset.stream = status;
  stream.textContent =
    STREAM_WORDS[status] + (status === "reconnecting" && attempt > 1 ? ` (attempt ${attempt})` : "");
}

export async function render(view, [id], app) {
  const sessionId = Number(id);
  const session = await api.getSession(sessionId);
  const [patient, personalizers] = await Promise.all([
    api.getPatient(session.patient_id),
    api.listPersonalizers(),
  ]);
  const method = personalizers.find((p) => p.name === session.personalizer);
  const state = { session, iterations: [], busy: false };
  let frame = null;
  let live = null;

  function redraw() {
    if (frame) return;
    frame = requestAnimationFrame(() => {
      frame = null;
      show(parts, state, setSession);
      parts.charts.update(state.iterations);
    });
  }

  function setSession(next) {
    state.session = next;
    redraw();
    if (ENDED.has(next.state)) {
      live?.close();
      showStream(parts.stream, "ended");
    }
  }

  async function act(action) {
    state.busy = true;
    parts.actionError.hidden = true;
    showControls(parts.controls, state);
    let next = state.session;
    try {
      next = await api.changeSession(sessionId, action);
    } catch (error) {
      if (error.status === 401) return;
      parts.actionError.textContent = describe(error, { thing: "session", action });
      parts.actionError.hidden = false;
      if (error.status === 409) next = await api.getSession(sessionId).catch(() => next);
    } finally {
      state.busy = false;
      setSession(next);
      showControls(parts.controls, state);
      const offered = parts.controls.element.querySelector(
        "button.primary:not([hidden]), a.primary:not([hidden])",
      );
      if (offered && !document.querySelector("dialog[open]")) offered.focus();
    }
  }

  const parts = buildPage(
    view,
    { session, patient, method },
    {
      act,
      askStop: () => parts.dialog.showModal(),
      stop: () => act("stop"),
      changed: setSession,
    },
  );
  live = sessionStream(sessionId, state, parts, setSession);
  show(parts, state, setSession);
  parts.charts.update(state.iterations);
  live.start(0);

  return () => {
    live.close();
    if (frame) cancelAnimationFrame(frame);
    parts.charts.destroy();
    if (parts.dialog.open) parts.dialog.close();
  };
}

/** The session's live events, each folded into `state`. */
function sessionStream(sessionId, state, parts, setSession) {
  return new SessionStream(sessionId, {
    status: (status, attempt) => showStream(parts.stream, status, attempt),
    snapshot(next, fresh) {
      state.iterations = state.iterations.concat(fresh);
      setSession(next);
    },
    iteration(iteration, next) {
      state.iterations.push(iteration);
      setSession(next);
    },
    session: setSession,
    notFound() {
      showStream(parts.stream, "ended");
      parts.actionError.textContent = "This session no longer exists on the server.";
      parts.actionError.hidden = false;
    },
  });
}
