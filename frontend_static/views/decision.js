// The clinician's decision on a finished result, each one signed (sign-dialog.js): accept
// the recommendation or another θ inside the range applied (an override, with its reason,
// when the verdict is not converged), reject with a reason, and revoke an acceptance.

import * as api from "../api.js";
import { Verdict } from "../constants.js";
import { h } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime, theta } from "../format.js";
import { signDialog } from "./sign-dialog.js";

/** A verdict, in words. */
export const VERDICT_NAMES = {
  [Verdict.converged]: "converged",
  [Verdict.not_converged]: "not converged",
  [Verdict.not_found]: "not found",
};

/** The dialog of an acceptance of θ = `value` (null: the recommendation). */
export function acceptSpec(session, value) {
  const result = session.result;
  const accepted = value ?? result.theta;
  const override = result.verdict !== Verdict.converged;
  const body = value === null ? {} : { theta: value };
  return {
    title: override ? "Override: accept a result that did not converge?" : "Accept this result?",
    meaning: `accepted θ = ${theta(accepted)} as the patient's personalized θ`,
    warning: override
      ? `The verdict is ${VERDICT_NAMES[result.verdict]} (${result.reason}). Accepting it ` +
        "overrides the verdict: the record keeps your reason beside your signature."
      : null,
    reason: override ? { label: "Why accept it anyway", hint: "Required for an override." } : null,
    confirm: override ? `Override and accept θ = ${theta(accepted)}` : `Accept θ = ${theta(accepted)}`,
    danger: override,
    send: (password, reason) =>
      api.decide(session.id, "accept", password, override ? { ...body, override_reason: reason } : body),
  };
}

export function rejectSpec(session) {
  return {
    title: "Reject this result?",
    meaning: "rejected: the result is not the patient's θ",
    warning: "The result stays on this session; the patient's θ does not change.",
    reason: { label: "Why reject it", hint: "Required: the record keeps it." },
    confirm: "Reject the result",
    danger: true,
    send: (password, reason) => api.decide(session.id, "reject", password, { reason }),
  };
}

export function revokeSpec(session) {
  const accepted = session.signatures.find((s) => s.action === "accept")?.theta;
  return {
    title: "Revoke this acceptance?",
    meaning: `revoked the acceptance of θ = ${theta(accepted)}: it is no longer the patient's θ`,
    warning:
      "The patient's personalized θ goes back to the one accepted before it, or to none. " +
      "A prosthesis set to this θ keeps it until it is configured again.",
    reason: { label: "Why revoke it", hint: "Required: the record keeps it." },
    confirm: "Revoke the acceptance",
    danger: true,
    send: (password, reason) => api.decide(session.id, "revoke", password, { reason }),
  };
}

/** The buttons of an undecided finished result; `decided` gets the session after one. */
export function decision(session, decided) {
  const result = session.result;
  const [low, high] = result.applied_range ?? [null, null];
  const open = (spec) => () => signDialog(spec, decided);
  return h(
    "div",
    { class: "decide", role: "group", "aria-label": "Decide on the result" },
    h(
      "p",
      {},
      "Nothing changes for the patient until you decide: an accepted θ becomes their " +
        "personalized synergy and the start of their next session. You sign each decision " +
        "with your password.",
    ),
    h(
      "div",
      { class: "actions" },
      result.acceptable
        ? bigButton("primary", `Accept θ = ${theta(result.theta)}…`, open(acceptSpec(session, null)))
        : null,
      bigButton("secondary", "Reject…", open(rejectSpec(session))),
    ),
    low === null ? null : otherTheta(session, low, high, decided),
  );
}

function otherTheta(session, low, high, decided) {
  const clamped = Math.min(Math.max(session.result.theta, low), high);
  const input = h("input", {
    type: "number",
    id: "accept-theta",
    step: "0.001",
    min: low.toFixed(3),
    max: high.toFixed(3),
    value: theta(clamped),
  });
  const accept = () => signDialog(acceptSpec(session, Number(Number(input.value).toFixed(3))), decided);
  return h(
    "div",
    { class: "accept-other" },
    h("label", { for: "accept-theta" }, `Or accept another θ (${theta(low)} to ${theta(high)})`),
    input,
    h("button", { type: "button", class: "button secondary", onclick: accept }, "Accept this θ…"),
  );
}

function bigButton(kind, words, onclick) {
  return h("button", { type: "button", class: `button big ${kind}`, onclick }, words);
}

/** A decided result: what was decided, each signature, and (while an acceptance stands)
 * the way to revoke it. */
export function decided(session, changed) {
  const revoked = session.revoked_at !== null;
  const current = session.accepted && !revoked && session.superseded_by === null;
  const words = revoked
    ? "Accepted, then revoked: this result is not the patient's θ."
    : !session.accepted
      ? "Rejected: the result stays on this session; the patient’s θ is unchanged."
      : current
        ? `✓ Accepted: θ ${theta(session.personalized_theta)} is the patient’s personalized synergy.`
        : `Accepted: θ ${theta(session.personalized_theta)} was the patient’s personalized ` +
          `synergy until session ${session.superseded_by}’s result was accepted.`;
  const kind = revoked ? "revoked" : !session.accepted ? "rejected" : current ? "accepted" : "superseded";
  return h(
    "div",
    { class: `decision ${kind}` },
    h("p", { class: "decision-words" }, words),
    h("ul", { class: "signatures" }, session.signatures.map(signatureLine)),
    current ? sendToProsthesis(session) : null,
    session.accepted && !revoked
      ? bigButton("secondary", "Revoke acceptance…", () => signDialog(revokeSpec(session), changed))
      : null,
  );
}

/** "Send θ 1.750 to the prosthesis": the patient's device picks it up and acknowledges it. */
function sendToProsthesis(session) {
  const status = h("p", { class: "hint configure-status", role: "status" });
  const button = bigButton(
    "primary",
    `Send θ = ${theta(session.personalized_theta)} to the prosthesis`,
    async () => {
      button.disabled = true;
      try {
        const sent = await api.configureProsthesis(session.id);
        status.textContent =
          `Sent to prosthesis ${sent.serial}: it holds θ once its device acknowledges ` +
          "(the patient's page shows since when).";
      } catch (failure) {
        status.textContent = describe(failure, { thing: "session" });
        button.disabled = false;
      }
    },
  );
  return h("div", { class: "configure" }, button, status);
}

/** "Signed by Dr Ada, 12 Jan 2026, 10:04: “accepted θ = 1.750 …” · override: why". */
export function signatureLine(signature) {
  const why = signature.reason
    ? ` · ${signature.override ? "override" : "reason"}: ${signature.reason}`
    : "";
  return h(
    "li",
    { class: "signature" },
    `Signed by ${signature.signed_by}, ${dateTime(signature.at)}: “${signature.meaning}”${why}`,
  );
}

/** Beside a patient's personalized θ: "Accepted from session 12 · converged" (linked), or
 * null without one. */
export function acceptedFrom(patient) {
  if (patient.personalized_theta === null) return null;
  const id = patient.personalized_session_id;
  const verdict = VERDICT_NAMES[patient.personalized_verdict] ?? "no verdict";
  return h(
    "span",
    { class: `accepted-from ${patient.personalized_verdict ?? ""}` },
    "Accepted from ",
    h("a", { href: `#/sessions/${id}` }, `session ${id}`),
    ` · ${verdict}`,
  );
}
