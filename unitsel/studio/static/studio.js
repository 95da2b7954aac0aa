// unitsel studio: the page's behaviour. Plain JavaScript over the JSON API of the same server
// (README: unitsel studio); nothing is loaded from anywhere else.
"use strict";

const $ = (id) => document.getElementById(id);
let answer = null;

function showError(message) {
  $("error").textContent = message;
  $("error").hidden = !message;
}

async function loadCorpus() {
  const response = await fetch("/api/corpus");
  const corpus = await response.json();
  $("lang").value = corpus.language;
  if (corpus.language === "en") $("text").placeholder = "bin blue at f two now";
  const missing = corpus.missing.length ? `; no clips of ${corpus.missing.join(" ")}` : "";
  $("corpus-summary").textContent =
    `${corpus.path} — ${corpus.language}, ${corpus.n_recordings} recordings, ` +
    `${corpus.n_usable_units} usable clips, ${corpus.fps} fps${missing}`;
}

async function pollStatus(stop) {
  while (!stop.done) {
    try {
      const s = await (await fetch("/api/status")).json();
      if (stop.done) break;
      const wait = s.waiting ? ` (${s.waiting} request(s) queued: one render at a time)` : "";
      if (s.total) {
        $("progress").max = s.total;
        $("progress").value = s.frames;
        $("status").textContent = `${s.stage} ${s.frames}/${s.total} frames${wait}`;
      } else {
        $("status").textContent = `${s.stage}…${wait}`;
      }
    } catch (e) { /* the next poll tries again */ }
    await new Promise((r) => setTimeout(r, 250));
  }
}

function requestBody() {
  const alignment = $("alignment-file").files[0];
  const fields = {
    lang: $("lang").value, rate: $("rate").value, alpha: $("alpha").value,
    beta: $("beta").value, speech: $("speech").checked,
  };
  if (alignment) {
    const form = new FormData();
    for (const [k, v] of Object.entries(fields)) form.append(k, String(v));
    form.append("alignment", alignment);
    const audio = $("audio-file").files[0];
    if (audio) form.append("audio", audio);
    const video = $("video-file").files[0];
    if (video) form.append("video", video);
    return { body: form };
  }
  return {
    body: JSON.stringify({ ...fields, text: $("text").value,
                           rate: Number(fields.rate), alpha: Number(fields.alpha),
                           beta: Number(fields.beta) }),
    headers: { "Content-Type": "application/json" },
  };
}

async function synthesize(event) {
  event.preventDefault();
  showError("");
  const button = $("synthesize");
  button.disabled = true;
  $("progress").hidden = false;
  $("progress").removeAttribute("value");
  const stop = { done: false };
  pollStatus(stop);
  try {
    const response = await fetch("/api/synthesize", { method: "POST", ...requestBody() });
    const data = await response.json();
    if (!response.ok) {
      showError(data.error || `the server answered ${response.status}`);
      $("status").textContent = "";
      return;
    }
    answer = data;
    show(data);
    const queued = data.queued_behind ? `, after ${data.queued_behind} queued request(s)` : "";
    $("status").textContent = `done${queued}`;
  } catch (e) {
    showError(`no answer from the studio server (${e})`);
    $("status").textContent = "";
  } finally {
    stop.done = true;
    button.disabled = false;
    $("progress").hidden = true;
  }
}

function show(data) {
  $("output").hidden = false;
  const video = $("video");
  video.src = data.video;
  video.load();
  $("summary").textContent = data.selection_summary +
    (data.notes.length ? " — " + data.notes.join("; ") : "");
  const links = [`<a href="${data.video}" download>speech.mp4</a>`];
  for (const [name, url] of Object.entries(data.cues)) {
    links.push(`<a href="${url}" download>${name}</a>`);
  }
  $("downloads").innerHTML = "Download: " + links.join(" ");
  drawTimeline(data);
  drawLips(data);
  $("unit-detail").hidden = true;
}

function fmt(x) { return Number(x).toFixed(3); }

function drawTimeline(data) {
  const timeline = $("timeline");
  timeline.innerHTML = "";
  for (const u of data.selection) {
    const cell = document.createElement("button");
    cell.type = "button";
    cell.className = "unit" + (u.join ? " join" : "") + (u.backoff ? " backoff" : "") +
      (u.label === "sil" ? " sil" : "");
    const source = `${u.recording_name} ${u.source_frames[0]}–${u.source_frames[1]}`;
    const backoff = u.backoff ? `<span class="tag">backoff → ${u.clip_label}</span>` : "";
    cell.innerHTML =
      `<b>${u.label}</b>${backoff}<span class="src">${source}</span>` +
      `<span class="cost">VD ${fmt(u.visual_distance)}</span>` +
      `<span class="cost">TG ${fmt(u.guide_distance)}</span>` +
      `<span class="cost">SD ${u.index === 0 ? "–" : u.natural_join ? "natural" :
                                 fmt(u.shape_distance)}</span>`;
    cell.title = `${u.label} ${fmt(u.start)}–${fmt(u.end)} s from ${source}` +
      (u.join ? " (a join: the clip before is not its neighbour in the recording)" : "");
    cell.addEventListener("click", () => selectUnit(u, cell));
    timeline.appendChild(cell);
  }
}

function selectUnit(u, cell) {
  for (const c of document.querySelectorAll(".unit.active")) c.classList.remove("active");
  cell.classList.add("active");
  const video = $("video");
  video.pause();
  video.currentTime = u.start + 0.5 / answer.fps;
  $("unit-detail").hidden = false;
  $("unit-text").textContent =
    `#${u.index + 1} ${u.label}: ${fmt(u.start)}–${fmt(u.end)} s, clip ${u.clip} ` +
    `(${u.clip_label}) from ${u.recording_name} frames ${u.source_frames[0]}–` +
    `${u.source_frames[1]}; VD ${fmt(u.visual_distance)}, TG ${fmt(u.guide_distance)}, ` +
    `SD ${fmt(u.shape_distance)}${u.join ? ", join" : u.index ? ", natural join" : ""}` +
    `${u.backoff ? `, backoff to ${u.clip_label} (D ${fmt(u.backoff_distance)})` : ""}; ` +
    `cost ${fmt(u.context_cost + u.guide_cost + u.join_cost + u.duration_cost +
                u.backoff_cost)}`;
  $("unit-strip").src = u.strip;
  drawLips(answer, u);
}

function drawLips(data, unit) {
  const canvas = $("lips");
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, pad = 24;
  ctx.clearRect(0, 0, w, h);
  const tracks = [["synthesis", data.lips.synthesis, "#c0392b"]];
  if (data.lips.recording) {
    const real = data.lips.recording;
    const r = real.correlation === null || real.correlation === undefined ? "" :
      `, r = ${real.correlation.toFixed(2)}`;
    tracks.push([`recording ${real.name} (${real.source}${r})`, real.inner_height, "#2c3e50"]);
  }
  const values = tracks.flatMap(([, v]) => v).filter((x) => x !== null);
  if (!values.length) return;
  const lo = Math.min(...values), hi = Math.max(...values) || lo + 1;
  const n = data.n_frames;
  const x = (k) => pad + (k + 0.5) / n * (w - 2 * pad);
  const y = (v) => h - pad - (v - lo) / Math.max(hi - lo, 1e-6) * (h - 2 * pad);
  ctx.fillStyle = "rgba(230, 126, 34, 0.55)";
  for (const u of data.selection) {
    if (u.join) ctx.fillRect(x(u.start * data.fps - 0.5) - 1, pad, 2, h - 2 * pad);
  }
  if (unit) {
    ctx.fillStyle = "rgba(52, 152, 219, 0.18)";
    ctx.fillRect(x(unit.start * data.fps - 0.5), pad,
                 (unit.end - unit.start) * data.fps / n * (w - 2 * pad), h - 2 * pad);
  }
  for (const [, v, colour] of tracks) {
    ctx.strokeStyle = colour;
    ctx.lineWidth = 2;
    ctx.beginPath();
    let pen = false;
    v.forEach((value, k) => {
      if (value === null) { pen = false; return; }
      if (pen) ctx.lineTo(x(k), y(value)); else ctx.moveTo(x(k), y(value));
      pen = true;
    });
    ctx.stroke();
  }
  ctx.fillStyle = "#555";
  ctx.font = "12px sans-serif";
  ctx.fillText(`${hi.toFixed(3)}`, 2, pad - 6);
  ctx.fillText(`${lo.toFixed(3)}`, 2, h - 6);
  ctx.fillText(`${data.duration.toFixed(2)} s`, w - pad - 40, h - 6);
  $("lips-legend").innerHTML = tracks.map(([name, , colour]) =>
    `<span style="color:${colour}">━ ${name}</span>`).join(" ") +
    " <span class=\"join-key\">▮ join</span> (canonical units; inter-ocular distance 1)";
}

function followVideo() {
  if (!answer) return;
  const t = $("video").currentTime;
  for (const [k, cell] of [...document.querySelectorAll(".unit")].entries()) {
    const u = answer.selection[k];
    cell.classList.toggle("playing", t >= u.start && t < u.end);
  }
}

$("synth-form").addEventListener("submit", synthesize);
$("video").addEventListener("timeupdate", followVideo);
loadCorpus().catch((e) => showError(`cannot read the corpus summary (${e})`));
