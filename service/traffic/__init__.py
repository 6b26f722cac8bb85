"""The service's traffic component: timed plan replies (``timed``), the reserved-request flow
(``reserved``) and the traffic keys (``keys``); see docs/traffic.md."""
