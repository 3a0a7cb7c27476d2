"""The theatre: watching policies play, without a browser. The layer between `report`
and `dashboard`: the dashboard draws it, `ism-lab render` films it.

    catalog.py    every policy a run folder or a sweep output folder holds (read from
                  their small files only), sorted and filtered; "train from here"'s copy
    players.py    a policy with its own experiment and its own random generator, ready
                  to act on a floor (trained or scripted)
    arena.py      two to four players on floors built alike, stepped in lockstep; the
                  scoreboard, the results table and its export
    recording.py  every decision of an episode in one compressed file: write, read, check
    video.py      frames into an .mp4 (imageio-ffmpeg) or a .gif (Pillow)
    film.py       the pieces together: players or a recording into a video file, drawn
                  by ism_lab/drawing/frames.py (the envs' render() draws with it too)

Nothing here writes into a folder it reads policies from: the catalog only reads, and
every file it writes goes where the caller says (`catalog.ensure_outside` checks it).
"""
