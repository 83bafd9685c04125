// Colour tuning panel: the working frame, its three masks live under HSV sliders, a suggestion
// from a click on the green disc, a detection check, and "save as profile" into the configuration.
// Talks only to /api/tune/* (web/tune.py) and PUT /api/config/vision to switch profiles at run time.

const COLOURS = ["green", "orange", "white"];
const AXES = [["h", 360], ["s", 100], ["v", 100]];

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key === "class") node.className = value;
    else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else node.setAttribute(key, value);
  }
  for (const child of children) node.append(child);
  return node;
}

async function imageRequest(api, method, path, body) {
  const init = { method, headers: { ...api.authHeaders() }, cache: "no-store" };
  if (body !== undefined) {
    if (body instanceof Blob) {
      init.body = body;
      init.headers["Content-Type"] = body.type || "application/octet-stream";
    } else {
      init.headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
  }
  const response = await fetch(path, init);
  if (!response.ok) {
    let payload = null;
    try { payload = await response.json(); } catch { payload = null; }
    throw new Error(payload && payload.detail ? (typeof payload.detail === "string" ? payload.detail : JSON.stringify(payload.detail)) : `HTTP ${response.status}`);
  }
  return response;
}

export async function mount(container, api) {
  if (!document.querySelector("link[data-panel='tune']")) {
    document.head.append(el("link", { rel: "stylesheet", href: "/static/panels/tune.css", "data-panel": "tune" }));
  }
  const status = el("div", { id: "tune-status", class: "muted" }, "Capture the camera picture or upload one, then click on the green disc.");
  const frame = el("img", { id: "tune-frame", alt: "working frame", class: "tune-frame" });
  const fileInput = el("input", { id: "tune-upload", type: "file", accept: "image/png,image/jpeg" });
  const profileSelect = el("select", { id: "tune-profile" });
  const nameInput = el("input", { id: "tune-name", type: "text", placeholder: "profile name", pattern: "[A-Za-z0-9_-]{1,40}" });
  const checkOut = el("span", { id: "tune-check" }, "");
  const masks = {};
  const sliders = {};
  let boxes = null;
  let pending = null;

  const say = (text) => { status.textContent = text; };

  function setBoxes(profile) {
    boxes = JSON.parse(JSON.stringify(profile));
    for (const colour of COLOURS) {
      for (const [axis] of AXES) {
        const [lo, hi] = boxes[colour][axis];
        sliders[colour][axis][0].value = lo;
        sliders[colour][axis][1].value = hi;
        sliders[colour][axis][2].textContent = `${lo}–${hi}`;
      }
    }
    refreshMasks();
  }

  async function refreshMask(colour) {
    if (!boxes || !frame.dataset.loaded) return;
    try {
      const response = await imageRequest(api, "POST", "/api/tune/mask", { colour, range: boxes[colour] });
      const url = URL.createObjectURL(await response.blob());
      if (masks[colour].src) URL.revokeObjectURL(masks[colour].src);
      masks[colour].src = url;
    } catch (error) { say(`mask ${colour}: ${error.message}`); }
  }

  function refreshMasks() { for (const colour of COLOURS) refreshMask(colour); }

  function onSlide(colour) {
    for (const [axis] of AXES) {
      const lo = Number(sliders[colour][axis][0].value);
      const hi = Number(sliders[colour][axis][1].value);
      // Hue may wrap (low > high passes through 0°); saturation and value may not.
      const pair = axis === "h" ? [lo, hi] : [Math.min(lo, hi), Math.max(lo, hi)];
      boxes[colour][axis] = pair;
      sliders[colour][axis][2].textContent = `${pair[0]}–${pair[1]}`;
    }
    clearTimeout(pending);
    pending = setTimeout(() => refreshMask(colour), 120);
  }

  async function loadFrame() {
    const response = await imageRequest(api, "GET", "/api/tune/frame.png");
    const url = URL.createObjectURL(await response.blob());
    await new Promise((resolve) => { frame.onload = resolve; frame.src = url; });
    frame.dataset.loaded = "1";
    refreshMasks();
  }

  async function loadProfiles(select) {
    const view = await api.request("GET", "/api/tune/profiles");
    profileSelect.replaceChildren(...Object.keys(view.profiles).map((name) => el("option", { value: name }, name)));
    const chosen = select && view.profiles[select] ? select : (view.active && view.profiles[view.active] ? view.active : Object.keys(view.profiles)[0]);
    profileSelect.value = chosen;
    setBoxes(view.profiles[chosen]);
    return view;
  }

  const colourRows = COLOURS.map((colour) => {
    masks[colour] = el("img", { id: `tune-mask-${colour}`, alt: `${colour} mask` });
    sliders[colour] = {};
    const controls = AXES.map(([axis, top]) => {
      const lo = el("input", { type: "range", min: "0", max: String(top), step: "1", id: `tune-${colour}-${axis}-lo`, oninput: () => onSlide(colour) });
      const hi = el("input", { type: "range", min: "0", max: String(top), step: "1", id: `tune-${colour}-${axis}-hi`, oninput: () => onSlide(colour) });
      const label = el("span", { class: "muted", id: `tune-${colour}-${axis}-value` }, "");
      sliders[colour][axis] = [lo, hi, label];
      return el("div", {}, `${axis.toUpperCase()} `, lo, hi, " ", label);
    });
    return el("div", { class: "tune-colour" },
      el("div", { class: "panel-title small" }, colour), masks[colour], ...controls);
  });

  frame.addEventListener("click", async (event) => {
    const rect = frame.getBoundingClientRect();
    const x = Math.round((event.clientX - rect.left) * frame.naturalWidth / rect.width);
    const y = Math.round((event.clientY - rect.top) * frame.naturalHeight / rect.height);
    say(`suggesting from (${x}, ${y})…`);
    try {
      const suggestion = await api.request("POST", "/api/tune/suggest", { x, y });
      setBoxes(suggestion.profile);
      say(`suggested from (${x}, ${y}): ${Object.entries(suggestion.samples).map(([k, v]) => `${k} ${v} px`).join(", ")}`);
    } catch (error) { say(`no suggestion: ${error.message}`); }
  });

  // The console refuses request bodies over 64 KiB: send the picture as a JPEG small enough.
  async function compact(file) {
    const bitmap = await createImageBitmap(file);
    const scale = Math.min(1, 1280 / Math.max(bitmap.width, bitmap.height));
    const canvas = document.createElement("canvas");
    canvas.width = Math.round(bitmap.width * scale);
    canvas.height = Math.round(bitmap.height * scale);
    canvas.getContext("2d").drawImage(bitmap, 0, 0, canvas.width, canvas.height);
    for (const quality of [0.92, 0.85, 0.75, 0.6, 0.45]) {
      const blob = await new Promise((resolve) => canvas.toBlob(resolve, "image/jpeg", quality));
      if (blob && blob.size <= 60 * 1024) return blob;
    }
    throw new Error("the picture is too detailed to send under 64 KiB; use a smaller one");
  }

  fileInput.addEventListener("change", async () => {
    const file = fileInput.files && fileInput.files[0];
    if (!file) return;
    try {
      await imageRequest(api, "POST", "/api/tune/frame", await compact(file));
      await loadFrame();
      say("picture uploaded: click on the green disc");
    } catch (error) { say(`upload: ${error.message}`); }
  });

  const captureButton = el("button", { type: "button", id: "tune-capture", onclick: async () => {
    try {
      await imageRequest(api, "POST", "/api/tune/capture");
      await loadFrame();
      say("camera picture captured: click on the green disc");
    } catch (error) { say(`capture: ${error.message}`); }
  } }, "Capture camera picture");

  // "Live": re-capture the camera picture about once a second and redraw the masks under the current boxes.
  let liveTimer = null;
  const liveBox = el("input", { type: "checkbox", id: "tune-live" });
  liveBox.addEventListener("change", () => {
    clearInterval(liveTimer);
    liveTimer = null;
    if (!liveBox.checked) return;
    let busy = false;
    liveTimer = setInterval(async () => {
      if (busy || !container.isConnected) return;
      busy = true;
      try {
        await imageRequest(api, "POST", "/api/tune/capture");
        await loadFrame();
      } catch (error) {
        say(`live: ${error.message}`);
        liveBox.checked = false;
        clearInterval(liveTimer);
      } finally { busy = false; }
    }, 1000);
  });

  const checkButton = el("button", { type: "button", id: "tune-check-button", onclick: async () => {
    try {
      const result = await api.request("POST", "/api/tune/check", { profile: boxes });
      checkOut.textContent = result.detected
        ? `pad found: x ${result.x.toFixed(3)} m, y ${result.y.toFixed(3)} m, z ${result.z.toFixed(3)} m${result.yaw_deg === null ? "" : `, yaw ${result.yaw_deg.toFixed(1)}°`}`
        : `pad not found (${result.note})`;
    } catch (error) { checkOut.textContent = `check: ${error.message}`; }
  } }, "Check detection");

  const saveButton = el("button", { type: "button", id: "tune-save", onclick: async () => {
    const name = nameInput.value.trim();
    if (!/^[A-Za-z0-9_-]{1,40}$/.test(name)) { say("name the profile: 1–40 letters, digits, - or _"); return; }
    try {
      const saved = await api.request("POST", "/api/tune/save", { name, profile: boxes });
      await loadProfiles(name);
      say(`saved profile ${saved.name} to ${saved.path} (${saved.note})`);
    } catch (error) { say(`save: ${error.message}`); }
  } }, "Save as profile");

  const useButton = el("button", { type: "button", id: "tune-use", onclick: async () => {
    try {
      const config = await api.request("PUT", "/api/config/vision", { profile: profileSelect.value });
      say(`vision now uses profile ${config.profile}`);
    } catch (error) { say(`switch profile: ${error.message}`); }
  } }, "Use in flight");

  profileSelect.addEventListener("change", () => loadProfiles(profileSelect.value).catch((error) => say(error.message)));

  container.append(
    el("div", { class: "panel-title" }, "Colour tuning ", el("span", { class: "muted" }, "HSV boxes of thesis Table 4.1, for today's light")),
    el("div", {}, captureButton, " ", el("label", {}, liveBox, " live"), " or upload ", fileInput, " · profile ", profileSelect, " ", useButton),
    el("div", { class: "tune-row" }, frame),
    status,
    el("div", { class: "tune-colours" }, ...colourRows),
    el("div", { class: "tune-row" }, checkButton, " ", checkOut),
    el("div", { class: "tune-row" }, nameInput, " ", saveButton),
  );
  try { await loadProfiles(); } catch (error) { say(`profiles: ${error.message}`); }
}
