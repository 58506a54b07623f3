// DecodeLog: decodes an LCM log the way lcm-spy decodes what it hears, and prints each message as
// one JSON line, for tests/spy/test_spy.py to compare with the Python decoder and beamlog.
// lcm-spy's path (lcm.spy.Spy$MySubscriber): the message's first 8 bytes are the fingerprint,
// lcm.spy.LCMTypeDatabase (the class discovery over the class path that lcm-spy runs at start)
// gives the class, and its constructor (DataInput) decodes. A message whose type is not found is
// printed with "type": null.
//
// usage: java -cp lcm.jar:smartbeam_types.jar:CLASSES DecodeLog LOGFILE
import java.io.DataInputStream;
import java.io.ByteArrayInputStream;
import java.io.DataInput;
import java.io.EOFException;
import java.lang.reflect.Array;
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;

import lcm.logging.Log;
import lcm.spy.LCMTypeDatabase;

public class DecodeLog {
  static String value(Object v) {
    if (v == null) return "null";
    if (v.getClass().isArray()) {
      StringBuilder b = new StringBuilder("[");
      for (int i = 0; i < Array.getLength(v); ++i) b.append(i > 0 ? "," : "").append(value(Array.get(v, i)));
      return b.append("]").toString();
    }
    if (v instanceof Double) {
      double d = (Double) v;
      // Double.toString round-trips exactly; JSON has no NaN or Infinity
      return Double.isFinite(d) ? Double.toString(d) : "\"" + d + "\"";
    }
    if (v instanceof String) return "\"" + v + "\"";
    return v.toString();
  }

  public static void main(String[] args) throws Exception {
    if (args.length != 1) {
      System.err.println("usage: DecodeLog LOGFILE");
      System.exit(2);
    }
    LCMTypeDatabase db = new LCMTypeDatabase();
    Log log = new Log(args[0], "r");
    long n = 0;
    try {
      while (true) {
        Log.Event ev = log.readNext();
        n++;
        long fp = 0;
        for (int i = 0; i < 8 && i < ev.data.length; ++i) fp = (fp << 8) | (ev.data[i] & 0xff);
        Class<?> cls = db.getClassByFingerprint(fp);
        StringBuilder b = new StringBuilder();
        b.append("{\"channel\":\"").append(ev.channel).append("\",\"log_utime\":").append(ev.utime);
        if (cls == null) {
          System.out.println(b.append(",\"type\":null}"));
          continue;
        }
        Object o = cls.getConstructor(DataInput.class).newInstance(new DataInputStream(new ByteArrayInputStream(ev.data)));
        b.append(",\"type\":\"").append(cls.getName()).append("\"");
        for (Field f : cls.getFields()) {
          if (Modifier.isStatic(f.getModifiers())) continue;
          b.append(",\"").append(f.getName()).append("\":").append(value(f.get(o)));
        }
        System.out.println(b.append("}"));
      }
    } catch (EOFException e) {
      // the end of the log
    }
    System.err.println("DecodeLog: " + n + " events");
  }
}
