from web_helpers import live_server, make_client, task_dir, task_set  # noqa: F401 - fixtures
