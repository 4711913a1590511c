// The method (personalizer) and its settings, for the new-session form's "Advanced" part:
// each named by its human label with a one-line description (both from the registry, via
// GET /api/personalizers); each tuning's defaults are filled in, and only the values a
// clinician changed are sent.

import { h, replace } from "../dom.js";
import { field, input, numberValue, select } from "../forms.js";

/** Labels of the settings the personalizers have today; a new one shows its own name. */
const LABELS = {
  dither_amplitude: "Dither amplitude a (θ)",
  omega_o: "Dither frequency ω_o (rad/reach)",
  optimizer_gain: "Optimizer gain k",
  init_iterations: "Warm-up reaches",
  filter_centre: "Filter centre (rad/reach)",
  filter_quality: "Filter quality Q",
  observer_gain: "Observer gain L",
  newton_region: "Newton region ε (θ)",
  gradient_scale: "Gradient scale c (θ²/score)",
  step_limit: "Step limit Δ_max (θ)",
  relative_degree: "Relative degree d (reaches)",
  highpass_corner: "High-pass corner (rad/reach)",
  // the preference curve's (personalizer/bayes_quadratic.py, its table of symbols)
  lag_feedthrough: "Lag feed-through γ_k (candidates)",
  lag_pole: "Lag poles p_k (candidates)",
  unit_reaches: "Reaches that set the score unit N_S",
  prior_mean: "Prior mean of (c, g, q) (score units)",
  prior_std: "Prior sd of (c, g, q)",
  novelty_prior_std: "Novelty prior sd κ (score units)",
  novelty_decay: "Novelty decay ρ (a reach)",
  sigma_0: "Noise prior σ_0 (score units)",
  sigma_weight: "Noise prior weight n_0 (reaches)",
  outlier_dof: "Outlier degrees of freedom ν",
  drift: "Drift of θ* δ (θ a reach)",
  change_allowance: "Change allowance k_c",
  change_threshold: "Change threshold h_c",
  change_jump: "Change jump Δ_c (θ)",
  change_gate: "Change gate g_c (θ)",
  change_drift: "Change drift δ_c (θ a reach)",
  change_cost_gate: "Change-cost gate z_κ (sds; 0: off)",
  prior_floor: "Move since the accepted session τ (θ)",
  explore_scale: "Exploration scale s_T",
  explore_cap: "Exploration cap c_T (θ)",
  explore_floor: "Exploration floor f_T (θ)",
  explore_hold: "Exploration hold H (reaches)",
  wide_probe: "Wide probe distance w (θ; 0: off)",
  wide_from: "Wide probes from reach R_w",
  samples: "Posterior samples S_q",
  learning_weight: "First reaches' extra noise w",
  learning_reaches: "Reaches to learn the task R",
  learner_weight: "Learner's first reaches' extra noise w",
  learner_sigma_weight: "Learner's noise prior weight n_0 (reaches)",
  learner_prior: "Prior odds against the learner b (nats)",
  // its local refit's (personalizer/bayes_local.py, bayes_evidence_local.py)
  bandwidth: "Local kernel width h (θ)",
  local_decay: "Local learning decay τ (reaches)",
  local_learning_weight: "Local first reaches' extra noise w",
  refine_from: "Local estimate from reach",
  refine_below: "Local estimate below the sd (θ)",
  sure_local: "Local curvature sureness (sds)",
  bias_weight: "Local bias weight",
  gap_weight: "Local gap weight",
  local_share: "Learner's share for the local refit p",
  refit_every: "Reaches between refits",
  sandwich_scale: "Local sd scale (sandwich)",
  // the learning fit's (personalizer/learning_fit.py, bayes_learning_fit.py)
  learning_bandwidth: "Learning fit kernel width h (θ)",
  learning_factors: "Candidate learning factors λ",
  learning_decays: "Candidate learning decays τ (reaches)",
  noise_power: "Noise growth with the cost α",
  learning_sure: "Learning fit curvature sureness (sds)",
  fit_sd_scale: "Learning fit sd scale",
  fit_prior: "Prior odds against learning in the fit b_f (nats)",
  fit_evidence_until: "Fit's evidence used until reach",
  refit_share: "Learner's share to refit after that p",
  // the misfit check on the reported sd (personalizer/misfit.py)
  misfit_from: "Misfit check reads from reach",
  misfit_reaches: "Misfit check needs reaches",
  misfit_bandwidth: "Misfit kernel width h (θ)",
  misfit_weight: "Misfit share added to the variance k",
  misfit_allowance: "Misfit its noise explains c (sds²)",
  tail_kurtosis: "Heavy-tail kurtosis κ_0",
  tail_power: "Heavy-tail narrowing power g",
};

/** A default as shown (six significant digits); left as shown, it is not sent. */
function shown(value) {
  if (value === null) return "";
  return Number.isInteger(value) ? String(value) : String(Number(value.toPrecision(6)));
}

/** A setting that is not a single number (a list, a switch) as it reads, fixed at its default. */
function fixedValue(value) {
  if (Array.isArray(value)) return value.join(", ");
  if (typeof value === "boolean") return value ? "on" : "off";
  return typeof value === "number" || value === null ? shown(value) : String(value);
}

function fixedSetting(name, label, setting) {
  const value = fixedValue(setting.default);
  return h(
    "div",
    { class: "field fixed", dataset: { field: name } },
    h("span", { class: "label" }, label),
    h("p", { class: "static mono" }, value),
    h("p", { class: "hint" }, "Fixed at the default."),
  );
}

/** `personalizers` as GET /api/personalizers gives them. Returns {element, read(errors),
 * refused(message)}: `read` gives {personalizer, overrides}; `refused` shows the server's
 * refusal of the settings under them. */
export function personalizerFields(personalizers) {
  const chosen = personalizers.find((p) => p.default) ?? personalizers[0];
  const chooser = select(
    personalizers.map((p) => [p.name, p.default ? `${p.label} (recommended)` : p.label]),
    chosen.name,
  );
  const description = h("p", { class: "hint method-description", "aria-live": "polite" });
  const body = h("div", { class: "settings-grid" });
  const error = h("p", { class: "field-error", role: "alert", hidden: true });
  const inputs = new Map();

  function show() {
    const tuning = personalizers.find((p) => p.name === chooser.value);
    description.textContent = tuning.description;
    inputs.clear();
    replace(
      body,
      tuning.settings.map((setting) => {
        const name = `personalizer_settings.${setting.name}`;
        const label = LABELS[setting.name] ?? setting.name.replaceAll("_", " ");
        if (setting.kind === "numbers" || setting.kind === "other") {
          return fixedSetting(name, label, setting);
        }
        const control = input({
          type: "number",
          step: setting.kind === "integer" ? "1" : "any",
          value: shown(setting.default),
          placeholder: setting.nullable ? "none" : "",
          class: "mono",
        });
        inputs.set(setting.name, { control, setting });
        const standard = setting.default === null ? "none" : shown(setting.default);
        const empty = setting.nullable ? "; empty: none" : "";
        return field({ name, label, control, hint: `Default: ${standard}${empty}.` });
      }),
    );
  }
  chooser.addEventListener("change", show);
  show();

  function read(errors) {
    error.hidden = true;
    const overrides = {};
    for (const [name, { control, setting }] of inputs) {
      if (control.value.trim() === shown(setting.default)) continue; // left at the default
      const value = numberValue(control);
      const key = `personalizer_settings.${name}`;
      if (value === null) {
        if (setting.nullable) overrides[name] = null;
        else errors.set(key, `Required (default ${shown(setting.default)}).`);
      } else if (!Number.isFinite(value)) errors.set(key, "Enter a number.");
      else if (setting.kind === "integer" && !Number.isInteger(value)) {
        errors.set(key, "Enter a whole number.");
      } else overrides[name] = value;
    }
    return { personalizer: chooser.value, overrides };
  }

  function refused(message) {
    error.textContent = message;
    error.hidden = false;
  }

  const element = h(
    "fieldset",
    { class: "personalizer" },
    h("legend", {}, "How θ is searched for"),
    field({ name: "personalizer", label: "Method", control: chooser }),
    description,
    h("p", { class: "hint" }, "Its settings (the defaults are filled in):"),
    body,
    error,
  );
  return { element, read, refused };
}
