// A decision the clinician signs: a modal saying the sentence they sign, asking for their
// reason where one is needed and for their password. Nothing is sent until they confirm;
// Escape or "Cancel" closes it and changes nothing; a wrong password keeps it open.

import { ErrorCode } from "../constants.js";
import { h, uniqueId } from "../dom.js";
import { describe } from "../errors.js";

/**
 * Open the dialog for `spec`:
 *   title, meaning (the sentence signed), warning (optional, shown first),
 *   reason ({label, hint}: required, or null), confirm (the button's words), danger (bool),
 *   send(password, reason) → the session as the server answers.
 * `done(session)` runs once the server took the decision.
 */
export function signDialog(spec, done) {
  const parts = dialogParts(spec);
  document.body.append(parts.dialog);
  parts.dialog.addEventListener("close", () => parts.dialog.remove());
  parts.cancel.addEventListener("click", () => parts.dialog.close());
  parts.form.addEventListener("submit", (event) => {
    event.preventDefault();
    submit(spec, parts, done);
  });
  parts.dialog.showModal();
  (parts.reason ?? parts.password).focus();
  return parts.dialog;
}

function dialogParts(spec) {
  const titleId = uniqueId("sign-title");
  const reason = spec.reason ? h("textarea", { rows: 3, maxlength: 2000 }) : null;
  const reasonId = uniqueId("sign-reason");
  if (reason) reason.id = reasonId;
  const passwordId = uniqueId("sign-password");
  const password = h("input", {
    type: "password",
    id: passwordId,
    autocomplete: "current-password",
    maxlength: 200,
  });
  const error = h("p", { class: "action-error", role: "alert", hidden: true });
  const cancel = h("button", { type: "button", class: "button big secondary" }, "Cancel");
  const confirm = h(
    "button",
    { type: "submit", class: `button big ${spec.danger ? "danger" : "primary"}` },
    spec.confirm,
  );
  const form = h(
    "form",
    { novalidate: true },
    spec.warning ? h("p", { class: "sign-warning" }, spec.warning) : null,
    h("p", { class: "hint" }, "You sign:"),
    h("blockquote", { class: "sign-meaning" }, `“${spec.meaning}”`),
    reason ? field(reasonId, spec.reason.label, reason, spec.reason.hint) : null,
    field(passwordId, "Your password, to sign", password, "Checked like a sign-in."),
    error,
    h("div", { class: "actions" }, cancel, confirm),
  );
  const dialog = h(
    "dialog",
    { class: `confirm sign${spec.danger ? " danger" : ""}`, "aria-labelledby": titleId },
    h("h2", { id: titleId }, spec.title),
    form,
  );
  return { dialog, form, reason, password, error, cancel, confirm };
}

function field(id, label, input, hint) {
  return h(
    "div",
    { class: "field" },
    h("label", { for: id }, label),
    input,
    hint ? h("span", { class: "hint" }, hint) : null,
  );
}

async function submit(spec, parts, done) {
  const reason = parts.reason ? parts.reason.value.trim() : null;
  if (parts.reason && !reason) return refuse(parts, parts.reason, "Write your reason first.");
  if (!parts.password.value) return refuse(parts, parts.password, "Type your password to sign.");
  parts.confirm.disabled = true;
  try {
    const session = await spec.send(parts.password.value, reason);
    parts.dialog.close();
    done(session);
  } catch (failure) {
    const wrong = failure.code === ErrorCode.wrong_password;
    if (wrong) parts.password.value = "";
    refuse(parts, wrong ? parts.password : null, describe(failure, { thing: "session" }));
  } finally {
    parts.confirm.disabled = false;
  }
}

function refuse(parts, input, words) {
  parts.error.textContent = words;
  parts.error.hidden = false;
  input?.focus();
}
