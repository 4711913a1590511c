// A simulated person's own grey-box parameters, for the new-session form.

import { h } from "../dom.js";
import { field, input, numberValue } from "../forms.js";

/** Where a custom person starts: the paper's subject A (eq. 9-11, Table II). */
const SUBJECT_A = {
  lam: [-158.15, 529.18, -293.34],
  phi: [0, 1, 0.068, 0.35],
  gamma: [0.839, 0.037],
  psi: [1, 0],
  sigma: 16.81,
};
const VECTORS = [
  ["lam", "λ: the preference map u(θ) = λ0 θ² + λ1 θ + λ2", 3, "Three numbers; λ0 below 0."],
  ["phi", "Φ: adaptation matrix", 4, "Four numbers, row by row; must be stable."],
  ["gamma", "Γ: input vector", 2, "Two numbers."],
  ["psi", "Ψ: output vector", 2, "Two numbers."],
];
export const SUBJECT_FIELDS = [
  "subject",
  ...VECTORS.map(([key]) => `subject.${key}`),
  "subject.sigma",
];

/** The model's parameter names as the form shows them: lam[0] → λ0, phi → Φ. */
export function symbols(text) {
  return text
    .replace(/\b[Ll]am\[(\d)\]/g, "λ$1")
    .replace(/\b[Ll]am\b/g, "λ")
    .replace(/\b[Pp]hi\b/g, "Φ")
    .replace(/\b[Gg]amma\b/g, "Γ")
    .replace(/\b[Pp]si\b/g, "Ψ")
    .replace(/\b[Ss]igma\b/g, "σ");
}

function numbersOf(text) {
  return text
    .trim()
    .split(/[\s,;]+/)
    .filter(Boolean)
    .map(Number);
}

/** {element, read(errors), place(byField)}: `read` gives the parameters (and adds to
 * `errors` what is wrong); `place` moves the server's whole-subject errors about one
 * parameter next to that parameter, in the form's symbols. */
export function subjectFields() {
  const inputs = {};
  const element = h(
    "fieldset",
    { class: "custom-subject" },
    h("legend", {}, "Custom parameters (start: subject A)"),
    VECTORS.map(([key, label, , hint]) => {
      inputs[key] = input({ value: SUBJECT_A[key].join(" "), class: "mono", spellcheck: "false" });
      return field({ name: `subject.${key}`, label, control: inputs[key], hint });
    }),
    field({
      name: "subject.sigma",
      label: "σ: reach-to-reach variation of the score",
      control: (inputs.sigma = input({
        type: "number",
        step: "any",
        min: "0",
        max: "100",
        value: String(SUBJECT_A.sigma),
      })),
      hint: "0 to 100 score units.",
    }),
  );

  function read(errors) {
    const parameters = {};
    for (const [key, , count] of VECTORS) {
      const values = numbersOf(inputs[key].value);
      if (values.length !== count || values.some((x) => !Number.isFinite(x))) {
        errors.set(`subject.${key}`, `Enter ${count} numbers.`);
      }
      parameters[key] = key === "phi" ? [values.slice(0, 2), values.slice(2, 4)] : values;
    }
    const sigma = numberValue(inputs.sigma);
    if (sigma === null || !(sigma >= 0 && sigma <= 100)) {
      errors.set("subject.sigma", "A number from 0 to 100.");
    }
    parameters.sigma = sigma;
    return parameters;
  }

  function place(byField) {
    const whole = byField.get("subject");
    const about = whole?.match(/^(lam|phi)\b/i)?.[1]?.toLowerCase();
    if (about && !element.hidden && !byField.has(`subject.${about}`)) {
      byField.delete("subject");
      byField.set(`subject.${about}`, whole);
    }
    for (const [name, message] of byField) byField.set(name, symbols(message));
    return byField;
  }

  return { element, read, place };
}
