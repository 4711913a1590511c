// The API client: every call to the SynergyFit service (docs/api.md) goes through here.
//
// The bearer token lives in sessionStorage (this tab only, gone when the browser closes).
// A 401 on any call means the sign-in is over (expired, or the account was deactivated): the
// token is dropped and `onSignedOut` (set by app.js) takes the clinician to the sign-in page.
// The one exception is a decision signed with a wrong password (`wrong-password`): the
// sign-in stands, and the dialog asks again.

import { ErrorCode } from "./constants.js";

const TOKEN_KEY = "synergyfit.token";

export class ApiError extends Error {
  /** `status` is the HTTP status (0: the server could not be reached); `body` the parsed
   * JSON answer, if any. */
  constructor(status, body, path) {
    super(typeof body?.detail === "string" ? body.detail : `HTTP ${status} from ${path}`);
    this.name = "ApiError";
    this.status = status;
    this.body = body;
    this.path = path;
  }

  get detail() {
    return this.body?.detail;
  }

  /** The server's stable, machine-readable reason ("sign-in-expired", "already-exists"…):
   * what the dashboard switches on. The detail's wording may change; the code does not. */
  get code() {
    return this.body?.code ?? null;
  }
}

let signedOutHandler = () => {};

/** `handler(code)` runs when the server refuses the token; `code` says why. */
export function onSignedOut(handler) {
  signedOutHandler = handler;
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

function forgetToken() {
  sessionStorage.removeItem(TOKEN_KEY);
}

/** End this sign-in on the server (the token dies, its live streams close), then forget the
 * token; it is forgotten even when the server cannot be reached. */
export async function signOut() {
  try {
    if (token()) await request("POST", "/api/auth/sign-out");
  } catch {
    // already refused, or unreachable: the token is dropped all the same
  } finally {
    forgetToken();
  }
}

/** The server refused the token (`code` says why): drop it and leave for the sign-in page. */
export function refused(code) {
  forgetToken();
  signedOutHandler(code);
}

async function request(
  method,
  path,
  { json, form, authenticated = true, blob = false, paged = false } = {},
) {
  const headers = { Accept: blob ? "*/*" : "application/json" };
  let body;
  if (json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(json);
  } else if (form !== undefined) {
    body = new URLSearchParams(form);
  }
  if (authenticated && token()) headers.Authorization = `Bearer ${token()}`;
  let response;
  try {
    response = await fetch(path, { method, headers, body });
  } catch {
    throw new ApiError(0, null, path);
  }
  if (response.ok && blob) {
    const disposition = response.headers.get("Content-Disposition") ?? "";
    return { blob: await response.blob(), filename: disposition.match(/filename="([^"]+)"/)?.[1] };
  }
  const text = await response.text();
  let parsed = null;
  try {
    parsed = text ? JSON.parse(text) : null;
  } catch {
    parsed = { detail: text };
  }
  if (!response.ok) {
    const error = new ApiError(response.status, parsed, path);
    if (response.status === 401 && authenticated && error.code !== ErrorCode.wrong_password) {
      refused(error.code);
    }
    throw error;
  }
  return paged ? { items: parsed, next: response.headers.get("Next-Cursor") } : parsed;
}

/** Every item of a list the server answers in pages: follows `Next-Cursor` to the last. */
async function everyPage(path) {
  const items = [];
  let cursor = null;
  do {
    const separator = path.includes("?") ? "&" : "?";
    const url = cursor === null ? path : `${path}${separator}cursor=${encodeURIComponent(cursor)}`;
    const answer = await request("GET", url, { paged: true });
    items.push(...answer.items);
    cursor = answer.next;
  } while (cursor !== null);
  return items;
}

// --- sign-in ------------------------------------------------------------------------------

/** `clinicId`: only when the server asked for it (`clinic-needed`: one email and password in
 * several clinics). */
export async function signIn(email, password, clinicId = null) {
  const form = { username: email, password, ...(clinicId ? { clinic_id: clinicId } : {}) };
  const answer = await request("POST", "/api/auth/token", {
    form,
    authenticated: false,
  });
  sessionStorage.setItem(TOKEN_KEY, answer.access_token);
  return answer;
}

export const me = () => request("GET", "/api/auth/me");
/** The clinic's name and time zone. */
export const clinic = () => request("GET", "/api/clinic");

// --- administration (admins only) ---------------------------------------------------------

export const listClinicians = () => request("GET", "/api/clinicians");
export const createClinician = (fields) => request("POST", "/api/clinicians", { json: fields });
export const changeClinician = (id, fields) =>
  request("PATCH", `/api/clinicians/${id}`, { json: fields });
export const resetPassword = (id, password) =>
  request("POST", `/api/clinicians/${id}/password`, { json: { password } });
/** `filters`: {clinician_id, action, patient_id, since, until} (empty ones left out). */
export function auditLog(filters) {
  const query = new URLSearchParams(
    Object.entries(filters).filter(([, value]) => value !== "" && value !== null),
  );
  return everyPage(`/api/audit?${query}`);
}

// --- patients -----------------------------------------------------------------------------

/** `archived` true: archived patients too (each says so in `archived_at`). */
export const listPatients = ({ archived = false } = {}) =>
  everyPage(`/api/patients${archived ? "?include_archived=true" : ""}`);
export const getPatient = (id) => request("GET", `/api/patients/${id}`);
/** action: "archive" or "restore". */
export const archivePatient = (id, action) => request("POST", `/api/patients/${id}/${action}`);
export const createPatient = (fields) => request("POST", "/api/patients", { json: fields });
/** The server's limits of a patient's lengths, cm: {residual_limb_cm: [min, max], …}, from its
 * OpenAPI schema (so the form never states other limits than the server keeps). */
export async function patientLimits() {
  const schema = await request("GET", "/openapi.json", { authenticated: false });
  const properties = schema.components.schemas.PatientFields.properties;
  const limits = {};
  for (const name of ["residual_limb_cm", "upper_arm_cm", "forearm_cm"]) {
    const number = properties[name].anyOf.find((option) => option.type === "number");
    limits[name] = [number.minimum, number.maximum];
  }
  return limits;
}
/** Which θ was on which prosthesis since when, oldest first. */
export const prosthesisHistory = (id) => request("GET", `/api/patients/${id}/prosthesis`);
/** Send the session's accepted θ to the patient's prosthesis. */
export const configureProsthesis = (id) => request("POST", `/api/sessions/${id}/configure`);
export const updatePatient = (id, fields) =>
  request("PATCH", `/api/patients/${id}`, { json: fields });

// --- sessions -----------------------------------------------------------------------------

/** `archived` true: archived sessions too. */
export const listSessions = (patientId, { archived = false } = {}) =>
  everyPage(`/api/patients/${patientId}/sessions${archived ? "?include_archived=true" : ""}`);
export const createSession = (patientId, body) =>
  request("POST", `/api/patients/${patientId}/sessions`, { json: body });
export const getSession = (id) => request("GET", `/api/sessions/${id}`);
export const listIterations = (id) => everyPage(`/api/sessions/${id}/iterations`);
/** action: "start", "pause", "resume", "stop", "archive" or "restore". */
export const changeSession = (id, action) => request("POST", `/api/sessions/${id}/${action}`);
export const issueDeviceToken = (id) => request("POST", `/api/sessions/${id}/device-token`);
/** A decision on a session's result, signed with the clinician's password: `action` is
 * "accept" (`body`: {theta?, override_reason?}), "reject" or "revoke" (`body`: {reason}). */
export const decide = (id, action, password, body) =>
  request("POST", `/api/sessions/${id}/${action}`, { json: { ...body, password } });
/** `theta` null: hold the θ about to be applied. */
export const holdTheta = (id, theta = null) =>
  request("POST", `/api/sessions/${id}/hold`, { json: theta === null ? {} : { theta } });
export const releaseTheta = (id) => request("POST", `/api/sessions/${id}/release`);
export const listNotes = (id) => request("GET", `/api/sessions/${id}/notes`);
export const addNote = (id, text) => request("POST", `/api/sessions/${id}/notes`, { json: { text } });
export const listPersonalizers = () => request("GET", "/api/personalizers");
/** A session's safe range and step: their defaults and the hard limits. */
export const safeRange = () => request("GET", "/api/safe-range");
/** The address of the session's live 3D view (a viser page, embedded in a frame). */
export const getView = (id) => request("GET", `/api/sessions/${id}/view`);
/** A short-lived signed link to the session's replay, to open in a new tab. */
export const replayLink = (id) => request("POST", `/api/sessions/${id}/replay-link`);

/** The WebSocket URL of a session's live events, after iteration `since` (no token: a URL
 * is written to logs; the token travels as a subprotocol, see `socketProtocols`). */
export function eventsUrl(sessionId, since) {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  const query = new URLSearchParams({ since: String(since) });
  return `${scheme}//${location.host}/api/sessions/${sessionId}/events?${query}`;
}

/** A browser WebSocket cannot send an Authorization header: it offers the token as the
 * subprotocol "bearer.<token>" beside "synergyfit", which the server answers with. */
export function socketProtocols() {
  return ["synergyfit", `bearer.${token() ?? ""}`];
}

/** An absolute URL on this server for a path (what a device on the network connects to). */
export function serverUrl(path, { websocket = false } = {}) {
  const secure = location.protocol === "https:";
  const scheme = websocket ? (secure ? "wss:" : "ws:") : location.protocol;
  return `${scheme}//${location.host}${path}`;
}

// --- reports and exports ------------------------------------------------------------------

export const REPORTS = {
  sessionPdf: (id) => ({ path: `/api/sessions/${id}/report.pdf`, file: `session-${id}.pdf` }),
  sessionCsv: (id) => ({ path: `/api/sessions/${id}/export.csv`, file: `session-${id}.csv` }),
  sessionJson: (id) => ({ path: `/api/sessions/${id}/export.json`, file: `session-${id}.json` }),
  /** The JSON export with every reach's trajectory (a device's or the simulated arm's). */
  sessionJsonWithTrajectories: (id) => ({
    path: `/api/sessions/${id}/export.json?trajectories=true`,
    file: `session-${id}-trajectories.json`,
  }),
  patientPdf: (id, code) => ({ path: `/api/patients/${id}/report.pdf`, file: `${code}.pdf` }),
};

/** Fetch a file with the bearer token and hand it to the browser as a download, under the
 * server's file name (Content-Disposition) or else `file`. */
export async function download({ path, file }) {
  const { blob, filename } = await request("GET", path, { blob: true });
  const url = URL.createObjectURL(blob);
  const link = document.createElement("a");
  link.href = url;
  link.download = filename ?? file;
  link.hidden = true;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}
