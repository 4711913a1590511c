// How values read on screen: states, tasks, θ, dates.

import { PauseReason, Role, SessionState, TaskKind } from "./constants.js";

export const STATE_WORDS = {
  [SessionState.created]: "Ready to start",
  [SessionState.running]: "Running",
  [SessionState.paused]: "Paused",
  [SessionState.finished]: "Finished",
  [SessionState.stopped]: "Stopped",
  [SessionState.failed]: "Failed",
};

/** Why the service paused a session, and what the clinician does next. */
export const PAUSE_WORDS = {
  [PauseReason.failed_reaches]:
    "reaches failed again and again: check the task and the patient, then resume or stop",
  [PauseReason.storage_unavailable]:
    "the database could not record reaches for too long (busy, or its disk full); none was lost: resume once it answers again",
};

export const ROLE_WORDS = { [Role.clinician]: "Clinician", [Role.admin]: "Administrator" };

export const TASK_WORDS = {
  [TaskKind.simulated]: "Simulated person",
  [TaskKind.kinematic]: "Simulated arm (kinematic)",
  [TaskKind.connected]: "Connected device",
  [TaskKind.imported]: "Imported (recorded elsewhere)",
};

export const MODE_WORDS = {
  init: "Warming up",
  gradient: "Gradient step",
  newton: "Newton step",
  explore: "Exploring",
  exploit: "Closing in on θ̂",
};

export const SIDE_WORDS = { left: "Left", right: "Right" };

/** The default safe range of θ (a session may have its own: its theta_min, theta_max). */
export const THETA_MIN = 0.8;
export const THETA_MAX = 2.4;

/** [lowest, highest]: the default range widened to every session's own (for a chart of many). */
export function widestRange(sessions) {
  return [
    Math.min(THETA_MIN, ...sessions.map((s) => s.theta_min)),
    Math.max(THETA_MAX, ...sessions.map((s) => s.theta_max)),
  ];
}

export function theta(value) {
  return value === null || value === undefined ? "—" : Number(value).toFixed(3);
}

export function number(value, digits = 1) {
  return value === null || value === undefined ? "—" : Number(value).toFixed(digits);
}

const DATE_TIME_PARTS = {
  year: "numeric",
  month: "short",
  day: "numeric",
  hour: "2-digit",
  minute: "2-digit",
};
let DATE_TIME = new Intl.DateTimeFormat(undefined, DATE_TIME_PARTS);

/** Show every time in the clinic's time zone (GET /api/clinic), as its reports do. */
export function useClinicZone(timeZone) {
  DATE_TIME = new Intl.DateTimeFormat(undefined, { ...DATE_TIME_PARTS, timeZone });
}

/** Server timestamps are UTC; some come without a zone marker. */
export function parseTime(text) {
  if (!text) return null;
  return new Date(/[zZ]|[+-]\d\d:?\d\d$/.test(text) ? text : `${text}Z`);
}

export function dateTime(text) {
  const date = parseTime(text);
  return date ? DATE_TIME.format(date) : "—";
}

export function stateWord(state) {
  return STATE_WORDS[state] ?? state;
}
