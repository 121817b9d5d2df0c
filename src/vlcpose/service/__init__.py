"""The localization service: `vlcpose serve` (its command line: `vlcpose.cli.serve`), its FastAPI
application (`app`), the pool of solver processes (`pool`, `worker`), the devices' poses (`store`) and the live map
(`static/`). Nothing here is imported by `import vlcpose`: the service's packages (FastAPI,
uvicorn, python-multipart: `pip install 'vlcpose[serve]'`) are needed only to run it."""
