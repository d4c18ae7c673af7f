// Mounts Foxglove Studio 1.48's <App> (from @foxglove/studio-base's UMD bundle) with:
//  - an in-memory layout storage seeded with the layout served at /layout.json, id "reach"
//    (select it with ?layoutId=reach);
//  - the "remote-file" data source only (?ds=remote-file&ds.url=...&time=...);
//  - an in-memory app configuration (telemetry off, no open dialog, no sign-in prompt).
// Status is published on window.__reach for the headless check (check.mjs).
/* global React, ReactDOM */
(function () {
  "use strict";
  const fg = window; // the UMD bundle puts its exports on `self`
  const status = (window.__reach = { mounted: false, layoutLoaded: false, errors: [] });

  function memoryAppConfiguration(defaults) {
    const values = new Map(Object.entries(defaults));
    const listeners = new Map();
    return {
      get: (key) => values.get(key),
      set: async (key, value) => {
        values.set(key, value);
        for (const cb of listeners.get(key) ?? []) cb(value);
      },
      addChangeListener: (key, cb) => {
        if (!listeners.has(key)) listeners.set(key, new Set());
        listeners.get(key).add(cb);
      },
      removeChangeListener: (key, cb) => listeners.get(key)?.delete(cb),
    };
  }

  function memoryLayoutStorage(seed) {
    // namespace -> Map(id -> layout)
    const spaces = new Map();
    const space = (ns) => {
      if (!spaces.has(ns)) spaces.set(ns, new Map());
      return spaces.get(ns);
    };
    for (const [ns, layout] of seed) space(ns).set(layout.id, layout);
    const clone = (x) => (x == undefined ? x : JSON.parse(JSON.stringify(x)));
    return {
      list: async (ns) => [...space(ns).values()].map(clone),
      get: async (ns, id) => clone(space(ns).get(id)),
      put: async (ns, layout) => {
        space(ns).set(layout.id, clone(layout));
        return clone(layout);
      },
      delete: async (ns, id) => {
        space(ns).delete(id);
      },
      migrateUnnamespacedLayouts: async () => {},
      importLayouts: async ({ fromNamespace, toNamespace }) => {
        for (const l of space(fromNamespace).values()) space(toNamespace).set(l.id, clone(l));
      },
    };
  }

  async function main() {
    const params = new URL(window.location.href).searchParams;
    const layoutId = params.get("layoutId") || "reach";
    const layoutData = await (await fetch("/layout.json", { cache: "no-store" })).json();
    status.layoutLoaded = true;
    const now = new Date().toISOString();
    const layout = {
      id: layoutId,
      name: "REACH (" + layoutId + ")",
      permission: "CREATOR_WRITE",
      baseline: { data: layoutData, savedAt: now },
      working: undefined,
      syncInfo: undefined,
    };
    const S = fg.AppSetting;
    const appConfiguration = memoryAppConfiguration({
      [S.TELEMETRY_ENABLED]: false,
      [S.CRASH_REPORTING_ENABLED]: false,
      [S.UPDATES_ENABLED]: false,
      [S.SHOW_OPEN_DIALOG_ON_STARTUP]: false,
      [S.HIDE_SIGN_IN_PROMPT]: true,
      [S.LAUNCH_PREFERENCE]: "web",
      [S.COLOR_SCHEME]: "dark",
      [S.TIMEZONE]: "UTC",
    });
    fg.overwriteFetch();
    await fg.waitForFonts();
    await fg.initI18n();
    const app = React.createElement(fg.App, {
      deepLinks: [window.location.href],
      dataSources: [new fg.RemoteDataSourceFactory()],
      appConfiguration,
      layoutStorage: memoryLayoutStorage([["local", layout]]),
      extensionLoaders: [],
      enableLaunchPreferenceScreen: false,
      enableGlobalCss: true,
    });
    ReactDOM.render(app, document.getElementById("root"));
    status.mounted = true;
  }

  main().catch((err) => {
    status.errors.push(String(err && err.stack ? err.stack : err));
    console.error("page.js failed:", err);
  });
})();
