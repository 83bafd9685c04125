// Extra panels (e.g. colour tuning) announced by GET /api/panels: each becomes a tab whose page
// is filled by the panel's own ES module, exporting mount(container, api).

import { api } from "./api.js";

export async function loadPanels(tabs) {
  let panels = [];
  try { panels = await api.panels(); } catch (error) { console.warn("panels:", error); return; }
  for (const panel of panels) {
    const page = document.createElement("section");
    page.className = "tab-page extra-page";
    page.id = `tab-${panel.id}`;
    page.hidden = true;
    document.getElementById("extra-pages").append(page);
    const tab = document.createElement("button");
    tab.type = "button";
    tab.className = "tab";
    tab.dataset.tab = panel.id;
    tab.textContent = panel.title;
    tabs.append(tab);
    try {
      const module = await import(`/static/panels/${panel.script}`);
      await module.mount(page, api);
    } catch (error) {
      page.textContent = `panel ${panel.title} failed to load: ${error.message}`;
    }
  }
}

export function wireTabs(tabs) {
  tabs.addEventListener("click", (event) => {
    const tab = event.target.closest(".tab");
    if (!tab) return;
    for (const other of tabs.querySelectorAll(".tab")) other.classList.toggle("active", other === tab);
    for (const page of document.querySelectorAll(".tab-page")) page.hidden = page.id !== `tab-${tab.dataset.tab}`;
  });
}
