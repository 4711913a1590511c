// The patient list: search by code or name; each patient's last session and personalized θ.

import * as api from "../api.js";
import { h, heading, replace } from "../dom.js";
import { dateTime, SIDE_WORDS, theta } from "../format.js";

export async function render(view) {
  const patients = await api.listPatients();
  const search = h("input", {
    type: "search",
    id: "patient-search",
    placeholder: "Code or name",
    autocomplete: "off",
    spellcheck: "false",
  });
  const count = h("p", { class: "count", role: "status", "aria-live": "polite" });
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
        h("th", { scope: "col" }, "Last session"),
        h("th", { scope: "col", class: "num" }, "Personalized θ"),
      ),
    ),
    body,
  );

  function show() {
    const words = search.value.trim().toLowerCase().split(/\s+/).filter(Boolean);
    const shown = patients.filter((p) => {
      const text = `${p.code} ${p.display_name ?? ""}`.toLowerCase();
      return words.every((word) => text.includes(word));
    });
    replace(
      body,
      shown.map((p) =>
        h(
          "tr",
          {},
          h("th", { scope: "row" }, h("a", { href: `#/patients/${p.id}` }, p.code)),
          h("td", {}, p.display_name ?? ""),
          h("td", {}, SIDE_WORDS[p.side] ?? "—"),
          h("td", {}, p.last_session_at ? dateTime(p.last_session_at) : "No session yet"),
          h("td", { class: "num theta" }, theta(p.personalized_theta)),
        ),
      ),
    );
    table.hidden = shown.length === 0;
    count.textContent = !patients.length
      ? "No patients yet. Add the first one with “New patient”."
      : shown.length === patients.length
        ? `${patients.length} patient${patients.length === 1 ? "" : "s"}`
        : `${shown.length} of ${patients.length} patients match “${search.value.trim()}”`;
  }
  search.addEventListener("input", show);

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
        { class: "search" },
        h("label", { for: "patient-search" }, "Search patients"),
        search,
      ),
      count,
      h("div", { class: "table-wrap" }, table),
    ),
  );
  show();
}
