"""The memory cores an agent can have, named once (kept free of torch: the CLI and the server read it)."""

AGENT_KINDS = ("temporal", "spatial")
