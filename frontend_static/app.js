// The dashboard's entry point: hash routes → views, the signed-in clinician, sign-out.
//
// Each view gets a fresh container and may return a cleanup function (the live view closes
// its event stream and charts there), run before the next view renders.

import * as api from "./api.js";
import { Role } from "./constants.js";
import { h, replace } from "./dom.js";
import { describe, signedOutMessage } from "./errors.js";
import { useClinicZone } from "./format.js";
import * as audit from "./views/audit.js";
import * as clinicians from "./views/clinicians.js";
import * as compare from "./views/compare.js";
import * as liveSession from "./views/live-session.js";
import * as newSession from "./views/new-session.js";
import * as patientForm from "./views/patient-form.js";
import * as patient from "./views/patient.js";
import * as patients from "./views/patients.js";
import * as signin from "./views/signin.js";

// [hash pattern, view, options]; `thing` names what a 404 there was about.
const ROUTES = [
  [/^#\/signin$/, signin.render, { public: true }],
  [/^#\/patients$/, patients.render],
  [/^#\/patients\/new$/, patientForm.renderNew],
  [/^#\/patients\/(\d+)$/, patient.render, { thing: "patient" }],
  [/^#\/patients\/(\d+)\/edit$/, patientForm.renderEdit, { thing: "patient" }],
  [/^#\/patients\/(\d+)\/sessions\/new$/, newSession.render, { thing: "patient" }],
  [/^#\/patients\/(\d+)\/compare\/([\d,]+)$/, compare.render, { thing: "patient" }],
  [/^#\/sessions\/(\d+)$/, liveSession.render, { thing: "session" }],
  [/^#\/clinicians$/, clinicians.render],
  [/^#\/audit$/, audit.render],
];
const HOME = "#/patients";

const main = document.getElementById("main");
let cleanup = null;
let notice = null;
let returnTo = null;

/** What every view may use. */
const app = {
  clinician: null,
  go(hash) {
    if (location.hash === hash) route();
    else location.hash = hash;
  },
  /** A message for the next view (the sign-in page shows why the clinician is there). */
  takeNotice() {
    const text = notice;
    notice = null;
    return text;
  },
  async signedIn() {
    await whoAndWhere();
    const next = returnTo && returnTo !== "#/signin" ? returnTo : HOME;
    returnTo = null;
    app.go(next);
  },
};

/** The signed-in clinician, their clinic (one email may have accounts in several), and the
 * clinic's time zone every time is shown in. */
async function whoAndWhere() {
  // one after the other: a refused sign-in is handled once, by the first
  app.clinician = await api.me();
  const clinic = await api.clinic();
  useClinicZone(clinic.timezone);
  document.getElementById("clinic-name").textContent = clinic.name;
  document.getElementById("clinic-zone").textContent = `Times: ${clinic.timezone}`;
  showClinician();
}

function showClinician() {
  const signedIn = Boolean(app.clinician);
  document.getElementById("who").hidden = !signedIn;
  document.getElementById("nav").hidden = !signedIn;
  for (const link of document.querySelectorAll("[data-admin]")) {
    link.hidden = app.clinician?.role !== Role.admin;
  }
  document.getElementById("who-name").textContent = signedIn
    ? `${app.clinician.display_name} (${app.clinician.email})`
    : "";
}

/** To the sign-in page; `comeBack`: after signing in, return to the page left. */
function toSignIn(message, { comeBack = true } = {}) {
  app.clinician = null;
  showClinician();
  notice = message;
  returnTo = comeBack && location.hash !== "#/signin" ? location.hash || HOME : null;
  app.go("#/signin");
}

api.onSignedOut((code) => toSignIn(signedOutMessage(code)));

document.getElementById("sign-out").addEventListener("click", async () => {
  await api.signOut();
  toSignIn("You have signed out.", { comeBack: false });
});

let navigation = 0;

function notFound(view) {
  view.append(
    h(
      "div",
      { class: "panel" },
      h("h1", { class: "view-title", tabindex: "-1" }, "Page not found"),
      h("p", {}, "This address is not part of the dashboard."),
      h("a", { href: HOME }, "Go to the patient list"),
    ),
  );
}

function failed(view, error, thing) {
  replace(
    view,
    h(
      "div",
      { class: "panel error", role: "alert" },
      h("h1", { class: "view-title", tabindex: "-1" }, "This page could not be shown"),
      h("p", {}, describe(error, { thing })),
      h("button", { type: "button", class: "button", onclick: route }, "Try again"),
      " ",
      h("a", { class: "button secondary", href: HOME }, "Go to the patient list"),
    ),
  );
}

async function route() {
  const ticket = ++navigation;
  if (cleanup) {
    const done = cleanup;
    cleanup = null;
    try {
      done();
    } catch {
      // a view that cannot clean up must not block the next one
    }
  }
  const hash = location.hash || HOME;
  const found = ROUTES.find(([pattern]) => pattern.test(hash));
  const view = h("div", { class: "view" });
  replace(main, view);
  if (!found) return notFound(view);
  const [pattern, render, options = {}] = found;
  if (!options.public && !api.token()) return toSignIn(notice);
  try {
    if (!options.public && !app.clinician) await whoAndWhere();
    const done = (await render(view, hash.match(pattern).slice(1), app)) ?? null;
    if (ticket !== navigation) done?.();
    else cleanup = done;
  } catch (error) {
    if (error?.status === 401 || ticket !== navigation) return;
    failed(view, error, options.thing);
  }
  const title = view.querySelector(".view-title");
  if (ticket === navigation && title && !view.contains(document.activeElement)) title.focus();
}

window.addEventListener("hashchange", route);
if (!location.hash) history.replaceState(null, "", HOME);
route();
