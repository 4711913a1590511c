// API errors in words a clinician understands, and 422 validation errors mapped to form fields.
// Every choice here is made on the error's `code` (or its status), never on the server's
// wording: the detail is only shown, as a last resort, when no code is known.

import { ApiError } from "./api.js";
import { ErrorCode } from "./constants.js";
import { STATE_WORDS } from "./format.js";

const ACTION_WORDS = {
  start: "started",
  pause: "paused",
  resume: "resumed",
  stop: "stopped",
  archive: "archived (stop it first)",
};

/** One sentence (or two) saying what went wrong and what to do about it. `context.thing`
 * names what was asked for ("patient", "session"); `context.action` a lifecycle action. */
export function describe(error, context = {}) {
  if (!(error instanceof ApiError)) {
    return "Something went wrong in the dashboard. Reload the page; if it happens again, tell your IT contact.";
  }
  const { status, detail, code } = error;
  if (status === 0) {
    return "Cannot reach the SynergyFit server. Check that it is running and that this computer is connected to it, then try again.";
  }
  if (code === ErrorCode.wrong_credentials) {
    return "The email or password is not right. Check them and try again.";
  }
  if (code === ErrorCode.wrong_password) {
    return "That is not your password: nothing was signed or changed. Type it again.";
  }
  if (status === 401) return signedOutMessage(code);
  if (status === 403) return "Your account is not allowed to do this. Ask an administrator.";
  if (status === 404) {
    const thing = context.thing ?? "item";
    return `This ${thing} was not found. It may have been removed, or the link is out of date.`;
  }
  if (code === ErrorCode.clinic_needed) {
    return "This email and password open an account in more than one clinic. Choose the clinic, then sign in.";
  }
  if (status === 409) return conflict(error, context);
  if (status === 422) return invalid(error);
  if (code === ErrorCode.too_many_sign_ins) return tooManyAttempts(error.body.retry_after_s);
  if (status >= 500) {
    return `The server ran into a problem (error ${status}). Try again; if it keeps happening, tell your IT contact.`;
  }
  return typeof detail === "string"
    ? sentence(detail)
    : `The server refused this (error ${status}).`;
}

/** Why the clinician is back at the sign-in page, from the refusal's code. */
export function signedOutMessage(code) {
  if (code === ErrorCode.sign_in_expired) return "Your sign-in has expired. Please sign in again.";
  if (code === ErrorCode.account_deactivated) {
    return "This account has been deactivated. Ask an administrator.";
  }
  return "You are no longer signed in. Please sign in again.";
}

function conflict(error, context) {
  const state = error.body?.state;
  if (state) {
    const now = (STATE_WORDS[state] ?? state).toLowerCase();
    const done = ACTION_WORDS[context.action] ?? "changed";
    return `The session is ${now} now, so it cannot be ${done}. The screen shows its current state.`;
  }
  if (error.code === ErrorCode.already_exists && context.thing === "patient" && context.value) {
    return `A patient with code ${context.value} already exists. Choose another code.`;
  }
  if (error.code === ErrorCode.already_exists) return "This is already taken. Choose another.";
  if (error.code === ErrorCode.another_session_live) {
    return `Session ${error.body.other_session_id} of this patient is running or paused: stop or finish it first.`;
  }
  if (error.code === ErrorCode.session_live) {
    return `Session ${error.body.other_session_id} of this patient is running or paused: stop it (or let it finish) before archiving the patient.`;
  }
  if (error.code === ErrorCode.archived) {
    const thing = context.thing ?? "record";
    return `This ${thing} is archived: restore it first. The screen shows it as it is now.`;
  }
  if (error.code === ErrorCode.not_archived) {
    return "This is not archived (any more). The screen shows it as it is now.";
  }
  if (error.code === ErrorCode.needs_override) {
    return "This result did not converge: accepting it needs your reason for the override.";
  }
  if (error.code === ErrorCode.no_prosthesis) {
    return "The patient’s record names no prosthesis: record its serial number (Edit patient), then send θ again.";
  }
  if (error.code === ErrorCode.not_accepted) {
    return "This result is not accepted (or its acceptance was already revoked). The screen shows it as it is now.";
  }
  if (error.code === ErrorCode.superseded) {
    return "A later session’s accepted θ is the patient’s synergy now: send that one to the prosthesis (or revoke it first).";
  }
  if (error.code === ErrorCode.already_decided) {
    return "This result was already accepted or rejected. The screen shows the decision.";
  }
  return sentence(error.detail || "This conflicts with the current state. Reload and try again.");
}

function invalid(error) {
  const detail = error.detail;
  if (error.code === ErrorCode.invalid_settings) return sentence(detail);
  const items = relevant(Array.isArray(detail) ? detail : []);
  const parts = items.map((item) => `${fieldLabel(path(item))}: ${fieldMessage(item)}`);
  return parts.length
    ? `Some values need correcting. ${parts.join(" ")}`
    : "Some values need correcting.";
}

function tooManyAttempts(seconds) {
  if (!seconds) return "Too many failed sign-ins. Wait a few minutes, then try again.";
  const wait = seconds >= 90 ? `about ${Math.ceil(seconds / 60)} minutes` : `${seconds} seconds`;
  return `Too many failed sign-ins. Wait ${wait}, then try again.`;
}

function sentence(text) {
  const trimmed = String(text).trim();
  if (!trimmed) return "";
  const first = trimmed[0].toUpperCase() + trimmed.slice(1);
  return /[.!?]$/.test(first) ? first : `${first}.`;
}

// --- 422: per field -----------------------------------------------------------------------

/** A pydantic error's location inside the body, without "body" and union-branch markers. */
function path(item) {
  return (item.loc ?? [])
    .filter((part, i) => !(i === 0 && part === "body"))
    .filter((part) => !(typeof part === "string" && (/\[/.test(part) || /^[A-Z]\w*$/.test(part))));
}

/** Drop the "should be 'A' or 'B'" half of a union error when the other half says more. */
function relevant(items) {
  const branches = items.filter(
    (item) => !(item.loc ?? []).some((p) => String(p).startsWith("literal[")),
  );
  return branches.length ? branches : items;
}

function fieldLabel(parts) {
  return parts.length ? parts.join(" ").replaceAll("_", " ") : "The form";
}

/** A limit from the error's ctx, or else the number its message names (the server may
 * leave ctx out so as not to echo the input). */
function limit(item, key) {
  const value = item.ctx?.[key];
  if (value !== undefined) return value;
  return String(item.msg ?? "").match(/-?\d+(\.\d+)?/)?.[0] ?? "the limit";
}

/** A length refused: of a list ("Tuple should have at least 3 items") or of a checked text,
 * such as a name, which pydantic calls a "Value" and counts in items. */
function lengthMessage(item) {
  const msg = String(item.msg ?? "Wrong number of values.");
  const text = msg.match(/^Value should have at (least|most) (\d+) items?/);
  if (!text) return sentence(msg.replace(/^Tuple/, "This"));
  if (text[1] === "least") return text[2] === "1" ? "Required." : `At least ${text[2]} characters.`;
  return `At most ${text[2]} characters.`;
}

/** The message for one pydantic error item, in plain words. `patterns` explains regexes. */
export function fieldMessage(item, patterns = {}) {
  switch (item.type) {
    case "missing":
      return "Required.";
    case "greater_than":
      return `Must be more than ${limit(item, "gt")}.`;
    case "greater_than_equal":
      return `Must be ${limit(item, "ge")} or more.`;
    case "less_than":
      return `Must be less than ${limit(item, "lt")}.`;
    case "less_than_equal":
      return `Must be ${limit(item, "le")} or less.`;
    case "string_too_short": {
      const n = limit(item, "min_length");
      return String(n) === "1" ? "Required." : `At least ${n} characters.`;
    }
    case "string_too_long":
      return `At most ${limit(item, "max_length")} characters.`;
    case "string_pattern_mismatch":
      return patterns[path(item).join(".")] ?? "Not in the expected format.";
    case "float_parsing":
    case "float_type":
    case "finite_number":
      return "Enter a number.";
    case "int_parsing":
    case "int_type":
    case "int_from_float":
      return "Enter a whole number.";
    case "enum":
    case "literal_error":
      return item.ctx?.expected
        ? `Choose one of: ${item.ctx.expected}.`
        : sentence(item.msg ?? "Not one of the choices.");
    case "too_short":
    case "too_long":
      return lengthMessage(item);
    case "extra_forbidden":
      return "This server does not know this setting.";
    case "value_error":
      return sentence(String(item.msg ?? "").replace(/^Value error, /, ""));
    default:
      return sentence(item.msg ?? "Not valid.");
  }
}

/**
 * Map a 422's items onto form fields. `fields` are the names the form shows (dotted for
 * nested values: "subject.lam"). Returns {byField: Map(name → message), rest: [message]}.
 */
export function fieldErrors(error, fields, patterns = {}) {
  const byField = new Map();
  const rest = [];
  const detail = error instanceof ApiError && Array.isArray(error.detail) ? error.detail : [];
  for (const item of relevant(detail)) {
    const parts = path(item).map(String);
    let field = null;
    for (let n = parts.length; n > 0 && !field; n -= 1) {
      const key = parts.slice(0, n).join(".");
      if (fields.includes(key)) field = key;
    }
    const message = fieldMessage(item, patterns);
    if (field && !byField.has(field)) byField.set(field, message);
    else if (!field) rest.push(`${fieldLabel(parts)}: ${message}`);
  }
  return { byField, rest };
}
