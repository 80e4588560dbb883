"""Plants: parameter dataclasses, nominal models for the controllers, and "true" plants."""
