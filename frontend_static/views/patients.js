// The patient list: search by code or name; each patient's running session (kept up to date
// while the list is open), last session and personalized θ; archived patients on request.

import * as api from "../api.js";
import { SessionState } from "../constants.js";
import { h, heading, replace } from "../dom.js";
import { describe } from "../errors.js";
import { dateTime, SIDE_WORDS, theta } from "../format.js";
import { acceptedFrom } from "./decision.js";

/** How often the list asks again, so a running session's reach count moves on by itself. */
export const REFRESH_MS = 4000;

/** "Session 12 running, reach 40 of 150" */
export function liveWords(live) {
  const doing = live.state === SessionState.paused ? "paused" : "running";
  return `Session ${live.id} ${doing}, reach ${live.scored_reaches} of ${live.iterations}`;
}

export async function render(view) {
  let patients = await api.listPatients();
  let shownJson = null;
  const search = h("input", {
    type: "search",
    id: "patient-search",
    placeholder: "Code or name",
    autocomplete: "off",
    spellcheck: "false",
  });
  const showArchived = h("input", { type: "checkbox", id: "show-archived" });
  const count = h("p", { class: "count", role: "status", "aria-live": "polite" });
  const problem = h("p", { class: "action-error", role: "alert", hidden: true });
  const body = h("tbody");
  const table = h(
    "table",
    { class: "table patients" },
    h("caption", { class: "visually-hidden" }, "Patients"),
    h(
      "thead",
      {},
      h(
        "tr",
        {},
        h("th", { scope: "col" }, "Code"),
        h("th", { scope: "col" }, "Name"),
        h("th", { scope: "col" }, "Side"),
        h("th", { scope: "col" }, "Now"),
        h("th", { scope: "col" }, "Last session"),
        h("th", { scope: "col", class: "num" }, "Personalized θ"),
      ),
    ),
    body,
  );

  function row(p) {
    const live = p.live_session;
    return h(
      "tr",
      { dataset: { patient: String(p.id) }, class: p.archived_at ? "archived" : null },
      h(
        "th",
        { scope: "row" },
        h("a", { href: `#/patients/${p.id}` }, p.code),
        p.archived_at ? [" ", h("span", { class: "archived-chip" }, "Archived")] : null,
      ),
      h("td", {}, p.display_name ?? ""),
      h("td", {}, SIDE_WORDS[p.side] ?? "—"),
      h(
        "td",
        { class: "live-cell" },
        live
          ? h(
              "a",
              {
                class: "live-session",
                href: `#/sessions/${live.id}`,
                dataset: { state: live.state },
              },
              liveWords(live),
            )
          : h("span", { class: "muted" }, "—"),
      ),
      h("td", {}, p.last_session_at ? dateTime(p.last_session_at) : "No session yet"),
      h("td", { class: "num theta" }, theta(p.personalized_theta), h("br"), acceptedFrom(p)),
    );
  }

  function show() {
    const words = search.value.trim().toLowerCase().split(/\s+/).filter(Boolean);
    const shown = patients.filter((p) => {
      const text = `${p.code} ${p.display_name ?? ""}`.toLowerCase();
      return words.every((word) => text.includes(word));
    });
    // Rebuilt only when something changed, so a refresh never takes the keyboard's place.
    const json = JSON.stringify(shown);
    if (json !== shownJson) replace(body, shown.map(row));
    shownJson = json;
    table.hidden = shown.length === 0;
    const archived = patients.filter((p) => p.archived_at).length;
    const total = `${patients.length} patient${patients.length === 1 ? "" : "s"}`;
    count.textContent = !patients.length
      ? showArchived.checked
        ? "No patients, archived or not."
        : "No patients yet. Add the first one with “New patient”."
      : shown.length === patients.length
        ? `${total}${archived ? `, ${archived} of them archived` : ""}`
        : `${shown.length} of ${patients.length} patients match “${search.value.trim()}”`;
  }

  async function refresh() {
    try {
      patients = await api.listPatients({ archived: showArchived.checked });
      problem.hidden = true;
    } catch (error) {
      if (error.status === 401) return;
      problem.textContent = `The list could not be updated: ${describe(error)}`;
      problem.hidden = false;
    }
    show();
  }
  search.addEventListener("input", show);
  showArchived.addEventListener("change", refresh);
  const timer = setInterval(refresh, REFRESH_MS);

  view.append(
    h(
      "div",
      { class: "view-head" },
      heading("Patients"),
      h("a", { class: "button primary", href: "#/patients/new" }, "New patient"),
    ),
    h(
      "div",
      { class: "panel" },
      h(
        "div",
        { class: "list-tools" },
        h(
          "div",
          { class: "search" },
          h("label", { for: "patient-search" }, "Search patients"),
          search,
        ),
        h(
          "div",
          { class: "choice show-archived" },
          showArchived,
          h("label", { for: "show-archived" }, "Show archived patients"),
        ),
      ),
      count,
      problem,
      h("div", { class: "table-wrap" }, table),
    ),
  );
  show();
  return () => clearInterval(timer);
}
