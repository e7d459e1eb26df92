"""The session state machine and what one step of it does."""
