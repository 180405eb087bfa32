"""The one error type of the add-on and the command line: bad input or a job that cannot go on.

Its text is one line naming where (`file:line:column: message`, or `file: frame N: message`);
the CLI prints it as `reenact: error: ...` and the operators report it (ops.reported), never a
traceback. The parsers' own kinds (ShotError, BvhError, ScheduleError, LibraryError, ...) are
subclasses, so one `except ReenactError` catches them all."""


class ReenactError(ValueError):
    def __init__(self, message, file=None, line=None, column=None, frame=None):
        self.message, self.file, self.line, self.column, self.frame = message, file, line, column, frame
        super().__init__(self.one_line())

    def one_line(self):
        where = ":".join(str(x) for x in (self.file, self.line, self.column) if x)
        if self.frame is not None:
            where = f"{where}: frame {self.frame}" if where else f"frame {self.frame}"
        text = str(self.message).strip().splitlines()
        text = text[0] if text else type(self).__name__
        return f"{where}: {text}" if where else text

    def __str__(self):
        return self.one_line()
