// TourPref pages: keys A/B/S, the busy indicator, the two question maps moving together (and switched on a
// narrow screen), printing the plan, and the depot picker of the upload form. No framework.
(function () {
  "use strict";
  var busy = document.getElementById("busy");

  function showBusy() {
    if (busy) busy.hidden = false;
    document.querySelectorAll("form.choose button, form[action$='/undo'] button").forEach(function (b) { b.disabled = true; });
  }

  // Any answer or undo form shows the indicator while the server computes the next pair.
  document.querySelectorAll("form.choose, form[action$='/undo']").forEach(function (f) {
    f.addEventListener("submit", function (ev) {
      if (f.dataset.sent) { ev.preventDefault(); return; }  // one submission per page
      f.dataset.sent = "1";
      showBusy();
    });
  });

  // Keys A and B choose a plan, S answers "about the same" (not while typing, not with modifiers).
  document.addEventListener("keydown", function (ev) {
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
    var t = ev.target;
    if (t && (t.tagName === "INPUT" || t.tagName === "TEXTAREA" || t.tagName === "SELECT" || t.isContentEditable)) return;
    var key = (ev.key || "").toLowerCase();
    var form = document.querySelector("form.choose[data-key='" + key + "']");
    if (!form) return;
    ev.preventDefault();
    if (form.requestSubmit) form.requestSubmit(); else form.submit();
  });

  // The result page's plan prints on its own (static/plan.css).
  document.querySelectorAll(".print-plan").forEach(function (b) {
    b.addEventListener("click", function () { window.print(); });
  });

  // The maps inside [data-sync-maps] show the same place: panning or zooming one moves the others. folium names
  // each map's global variable after its div's id. The scripts that create them run after this file, so the
  // maps are looked up once the document is parsed.
  document.addEventListener("DOMContentLoaded", function () {
    var maps = [];
    document.querySelectorAll("[data-sync-maps] .folium-map").forEach(function (div) {
      var m = window[div.id];
      if (m && typeof m.setView === "function") maps.push(m);
    });
    if (maps.length < 2) return;
    planToggle(maps);
    var following = false;
    maps.forEach(function (src) {
      src.on("move moveend zoomend", function () {
        if (following) return;  // a map moved by another one does not move the others again
        following = true;
        maps.forEach(function (dst) {
          if (dst !== src) dst.setView(src.getCenter(), src.getZoom(), { animate: false });
        });
        following = false;
      });
    });
  });

  // A narrow screen shows the question's two maps in one place, one at a time (static/app.css), switched by
  // the Plan A / Plan B buttons. Both maps keep their size while hidden, so they stay at one frame.
  function planToggle(maps) {
    var pair = document.querySelector(".pair[data-sync-maps]");
    var toggle = document.querySelector(".plan-toggle");
    if (!pair || !toggle) return;
    var buttons = toggle.querySelectorAll("button[data-show]");
    function show(side) {
      pair.dataset.show = side;
      buttons.forEach(function (b) { b.setAttribute("aria-pressed", b.dataset.show === side ? "true" : "false"); });
      maps.forEach(function (m) { m.invalidateSize({ animate: false }); });
    }
    buttons.forEach(function (b) { b.addEventListener("click", function () { show(b.dataset.show); }); });
    pair.classList.add("toggled");
    toggle.classList.add("ready");
    show("A");
  }

  // Upload form: preview the chosen regions and place the depot by clicking the map.
  var file = document.getElementById("upload-file");
  var mapDiv = document.getElementById("upload-map");
  if (file && mapDiv && window.L) {
    var map = null, layer = null, marker = null;
    var lon = document.getElementById("depot-lon"), lat = document.getElementById("depot-lat");
    function place(latlng) {
      lon.value = latlng.lng.toFixed(5);
      lat.value = latlng.lat.toFixed(5);
      if (marker) marker.setLatLng(latlng);
      else marker = L.circleMarker(latlng, { radius: 7, color: "#000", weight: 2, fillColor: "#ffd700", fillOpacity: 1 }).addTo(map);
    }
    file.addEventListener("change", function () {
      var f = file.files && file.files[0];
      if (!f) return;
      var reader = new FileReader();
      reader.onload = function () {
        var data;
        try { data = JSON.parse(reader.result); } catch (e) { return; }  // the server explains bad files
        mapDiv.hidden = false;
        if (!map) {
          map = L.map(mapDiv);
          map.on("click", function (e) { place(e.latlng); });
          window.tourprefViewLand(map);
        }
        if (layer) map.removeLayer(layer);
        try {
          layer = L.geoJSON(data, { style: { color: "#34495e", weight: 1, fillColor: "#8da0b3", fillOpacity: 0.5 } }).addTo(map);
          var b = layer.getBounds();
          if (b.isValid()) map.fitBounds(b.pad(0.1));
        } catch (e) { /* not drawable: the server will name the problem */ }
        if (lon.value && lat.value && isFinite(+lon.value) && isFinite(+lat.value)) place(L.latLng(+lat.value, +lon.value));
      };
      reader.readAsText(f);
    });
  }

  // The upload is sent without leaving the page, so a refused one keeps the chosen file, the preview and the
  // depot: the server's message (the page it answers with) is shown in the form, and an accepted upload goes
  // on to the start page that confirms it. Without fetch the form posts as usual.
  var uploadForm = document.getElementById("upload-form");
  if (uploadForm && window.fetch && window.FormData && window.DOMParser) {
    uploadForm.addEventListener("submit", function (ev) {
      ev.preventDefault();
      var button = uploadForm.querySelector("button[type=submit]");
      button.disabled = true;
      function refused(text) {
        var p = uploadForm.querySelector("[data-testid=upload-error]");
        if (!p) {
          p = document.createElement("p");
          p.className = "error";
          p.setAttribute("role", "alert");
          p.dataset.testid = "upload-error";
          uploadForm.insertBefore(p, uploadForm.querySelector(".grid"));
        }
        p.textContent = text;
        button.disabled = false;
      }
      fetch(uploadForm.action, { method: "POST", body: new FormData(uploadForm), credentials: "same-origin" })
        .then(function (r) {
          if (r.ok && r.redirected) { window.location.assign(r.url); return null; }
          return r.text().then(function (html) {
            var said = new DOMParser().parseFromString(html, "text/html").querySelector("[data-testid=upload-error]");
            refused(said ? said.textContent : "The upload was refused (HTTP " + r.status + ").");
          });
        })
        .catch(function () { refused("The upload did not reach the server: check the connection and try again."); });
    });
  }
})();
