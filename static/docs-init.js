// Starts Swagger UI on /docs (app/web/api_docs.py): a file of its own, since the page's
// Content-Security-Policy runs no inline script.
"use strict";
(() => {
  const box = document.getElementById("swagger-ui");
  window.ui = SwaggerUIBundle({
    url: box.dataset.openapiUrl,
    dom_id: "#swagger-ui",
    layout: "BaseLayout",
    deepLinking: true,
    showExtensions: true,
    showCommonExtensions: true,
    presets: [SwaggerUIBundle.presets.apis],
    validatorUrl: null, // no badge fetched from the validator's site: the page stays offline
  });
})();
