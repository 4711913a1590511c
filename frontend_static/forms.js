// Labelled form fields with their hint and error shown next to them.

import { h, uniqueId } from "./dom.js";

/**
 * A labelled control. `name` is the API field (dotted when nested: "subject.lam"); the error
 * for it is shown under the control and announced through aria-describedby.
 */
export function field({ name, label, control, hint, required = false, wide = false }) {
  const id = control.id || uniqueId(name.replaceAll(".", "-"));
  control.id = id;
  if (!control.name) control.name = name;
  const hintId = hint ? `${id}-hint` : null;
  const errorId = `${id}-error`;
  control.setAttribute("aria-describedby", [hintId, errorId].filter(Boolean).join(" "));
  if (required) control.required = true;
  return h(
    "div",
    { class: wide ? "field wide" : "field", dataset: { field: name } },
    h(
      "label",
      { for: id },
      label,
      required ? h("span", { class: "required" }, " (required)") : null,
    ),
    control,
    hint ? h("p", { class: "hint", id: hintId }, hint) : null,
    h("p", { class: "field-error", id: errorId, hidden: true }),
  );
}

/** A group of radio buttons (or checkboxes) with a legend; `options`: [{value, label, hint}]. */
export function choices({ name, legend, options, value, onchange }) {
  const errorId = uniqueId(`${name}-error`);
  return h(
    "fieldset",
    { class: "choices", dataset: { field: name } },
    h("legend", {}, legend),
    options.map((option) => {
      const id = uniqueId(`${name}-${option.value}`);
      return h(
        "div",
        { class: "choice" },
        h("input", {
          type: "radio",
          id,
          name,
          value: option.value,
          checked: option.value === value,
          disabled: option.disabled,
          "aria-describedby": errorId,
          onchange,
        }),
        h(
          "label",
          { for: id },
          option.label,
          option.hint ? h("span", { class: "hint" }, ` ${option.hint}`) : null,
        ),
      );
    }),
    h("p", { class: "field-error", id: errorId, hidden: true }),
  );
}

export function input(attributes = {}) {
  return h("input", { type: "text", autocomplete: "off", ...attributes });
}

export function select(options, value, attributes = {}) {
  return h(
    "select",
    attributes,
    options.map(([v, label]) => h("option", { value: v, selected: v === value }, label)),
  );
}

export function setFieldError(form, name, message) {
  const wrapper = form.querySelector(`[data-field="${CSS.escape(name)}"]`);
  if (!wrapper) return false;
  const error = wrapper.querySelector(".field-error");
  error.textContent = message;
  error.hidden = false;
  for (const control of wrapper.querySelectorAll("input, select, textarea")) {
    control.setAttribute("aria-invalid", "true");
  }
  return true;
}

export function clearErrors(form) {
  for (const error of form.querySelectorAll(".field-error")) {
    error.textContent = "";
    error.hidden = true;
  }
  for (const control of form.querySelectorAll("[aria-invalid]")) {
    control.removeAttribute("aria-invalid");
  }
  const summary = form.querySelector(".form-error");
  if (summary) {
    summary.textContent = "";
    summary.hidden = true;
  }
}

/** The message at the top of a form (role=alert, so it is announced). */
export function formError() {
  return h("div", { class: "form-error", role: "alert", tabindex: "-1", hidden: true });
}

export function showFormError(form, message) {
  const summary = form.querySelector(".form-error");
  summary.textContent = message;
  summary.hidden = false;
}

/** Show each field's error, put the rest at the top, and focus the first field in error. */
export function showErrors(form, byField, rest = [], summary = null) {
  const missed = [...rest];
  for (const [name, message] of byField) {
    if (!setFieldError(form, name, message)) missed.push(message);
  }
  const lead = summary ?? (byField.size ? "Please correct the fields marked below." : "");
  const text = [lead, ...missed].filter(Boolean).join(" ");
  if (text) showFormError(form, text);
  const first = form.querySelector("[aria-invalid='true']");
  if (first) first.focus();
  else form.querySelector(".form-error")?.focus?.();
}

/** A number from an input: null when empty, NaN when not a number. */
export function numberValue(control) {
  const text = control.value.trim();
  return text === "" ? null : Number(text);
}
