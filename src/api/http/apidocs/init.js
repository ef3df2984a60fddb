// The interactive API page: this server's /openapi.json, nothing from the internet
// (no validator badge). "Authorize" takes an API key once the server has keys.
window.ui = SwaggerUIBundle({
  url: "/openapi.json",
  dom_id: "#swagger-ui",
  deepLinking: true,
  validatorUrl: null,
});
