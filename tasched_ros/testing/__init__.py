"""Test scaffolding shipped with the package: stub peers for the message-contract tests."""
