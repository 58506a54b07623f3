// SpyProbe: runs lcm-spy itself (lcm.spy.Spy, its Swing window on $DISPLAY, e.g. Xvfb) on an LCM
// URL (until it has 50 messages on each of 4 channels of known types and its viewer has been open
// 1.5 s, at most SECONDS), opens its message viewer on one channel (the window a double click
// opens), then prints what lcm-spy's own channel table holds, for tests/spy/test_spy.py:
//   channel NAME type CLASS received N errors E
//   last NAME {"field":value,...}        (the last message lcm-spy decoded on that channel)
//   before_viewer NAME received N errors E   (VIEW_CHANNEL's counts just before its viewer opened:
//                                         lcm-spy counts an exception of an open viewer, a Swing
//                                         component updated from its LCM thread, as undecodable)
// and writes a screenshot of the screen (PNG) when asked.
//
// usage: java -cp lcm.jar:jchart2d.jar:smartbeam_types.jar:CLASSES SpyProbe URL SECONDS VIEW_CHANNEL [SCREENSHOT.png]
import java.awt.Rectangle;
import java.awt.Robot;
import java.awt.Toolkit;
import java.awt.image.BufferedImage;
import java.io.File;
import java.lang.reflect.Field;
import java.lang.reflect.Method;
import java.util.ArrayList;
import java.util.HashMap;
import javax.imageio.ImageIO;
import javax.swing.SwingUtilities;

import lcm.spy.ChannelData;
import lcm.spy.Spy;

public class SpyProbe {
  static Object field(Object o, String name) throws Exception {
    Field f = o.getClass().getDeclaredField(name);
    f.setAccessible(true);
    return f.get(o);
  }

  public static void main(String[] args) throws Exception {
    if (args.length < 3) {
      System.err.println("usage: SpyProbe URL SECONDS VIEW_CHANNEL [SCREENSHOT.png]");
      System.exit(2);
    }
    final Spy spy = new Spy(args[0]);
    final double seconds = Double.parseDouble(args[1]);
    final String view = args[2];
    @SuppressWarnings("unchecked")
    final HashMap<String, ChannelData> channels = (HashMap<String, ChannelData>) field(spy, "channelMap");
    // open the viewer of VIEW_CHANNEL as soon as lcm-spy has seen it (as a double click does); done
    // when the viewer has been open 1.5 s and 4 channels of known types have 50 messages each, or
    // after SECONDS
    long deadline = System.nanoTime() + (long) (seconds * 1e9), opened_at = 0;
    boolean opened = false;
    long before_received = -1, before_errors = -1;
    while (System.nanoTime() < deadline) {
      Thread.sleep(100);
      synchronized (spy) {
        int ready = 0;
        for (ChannelData c : new ArrayList<ChannelData>(channels.values()))
          if (c.cls != null && c.nreceived >= 50) ready++;
        if (opened && ready >= 4 && System.nanoTime() - opened_at > 1500000000L) break;
        final ChannelData cd = channels.get(view);
        if (!opened && cd != null) {
          before_received = cd.nreceived;
          before_errors = cd.nerrors;
          final Method m = Spy.class.getDeclaredMethod("createViewer", ChannelData.class);
          m.setAccessible(true);
          SwingUtilities.invokeAndWait(() -> {
            try {
              m.invoke(spy, cd);
              // beside lcm-spy's main window rather than over it (for the screenshot)
              java.awt.Window main = null;
              for (java.awt.Window w : java.awt.Window.getWindows())
                if (w != cd.viewerFrame && w.isShowing()) main = w;
              if (main != null && cd.viewerFrame != null)
                cd.viewerFrame.setLocation(main.getX() + main.getWidth() + 10, main.getY());
            } catch (Exception e) {
              throw new RuntimeException(e);
            }
          });
          opened = true;
          opened_at = System.nanoTime();
        }
      }
    }
    Thread.sleep(500);  // the viewer repaints at 4 Hz
    if (args.length > 3) {
      Rectangle screen = new Rectangle(Toolkit.getDefaultToolkit().getScreenSize());
      BufferedImage img = new Robot().createScreenCapture(screen);
      ImageIO.write(img, "png", new File(args[3]));
    }
    synchronized (spy) {
      for (ChannelData cd : new ArrayList<ChannelData>(channels.values())) {
        System.out.println("channel " + cd.name + " type " + (cd.cls == null ? "null" : cd.cls.getName()) + " received "
                           + cd.nreceived + " errors " + cd.nerrors);
        final Object last = cd.last;  // read once: lcm-spy's subscriber replaces it as messages come
        if (last != null) {
          StringBuilder b = new StringBuilder("{");
          for (Field f : last.getClass().getFields()) {
            if (java.lang.reflect.Modifier.isStatic(f.getModifiers())) continue;
            b.append(b.length() > 1 ? "," : "").append("\"").append(f.getName()).append("\":").append(DecodeLog.value(f.get(last)));
          }
          System.out.println("last " + cd.name + " " + b.append("}"));
        }
      }
    }
    System.out.println("before_viewer " + view + " received " + before_received + " errors " + before_errors);
    System.out.println("viewer " + (opened ? "opened" : "not opened") + " on " + view);
    System.exit(0);
  }
}
